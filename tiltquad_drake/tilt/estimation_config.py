"""The ``tilt.estimation`` section: what state the NMPC flies on.

- ``truth`` (default): the plant's true state, as the report's controller does.
- ``noisy``: the true state with the seeded Gaussian noise of ``tilt.sensor_noise``
  (:class:`~tiltquad_drake.tilt.systems.sensor_noise.StateNoise`). Giving a ``sensor_noise``
  σ > 0 without a mode is the older spelling of the same run (kept, same log bytes).
- ``ekf``: an :class:`~tiltquad_drake.tilt.systems.imu.Imu` and a
  :class:`~tiltquad_drake.tilt.systems.motion_capture.MotionCapture` sample the plant, and a
  :class:`~tiltquad_drake.tilt.systems.ekf.TiltQuadEkf` estimates the state and the external
  force; the NMPC reads the estimate and the estimated force is cancelled in its force command.
"""

# No ``from __future__ import annotations``: yaml_load_typed reads the dataclass field types.

import dataclasses
from typing import Self

from tiltquad_drake.core.validation import require_choice
from tiltquad_drake.tilt.systems.ekf import EkfConfig, check_sensor_timing
from tiltquad_drake.tilt.systems.imu import ImuConfig
from tiltquad_drake.tilt.systems.motion_capture import MotionCaptureConfig

ESTIMATION_MODES = ("truth", "noisy", "ekf")


@dataclasses.dataclass
class EstimationConfig:
    """The estimation mode and, for ``ekf``, the sensors and the filter."""

    mode: str = "truth"
    imu: ImuConfig = dataclasses.field(default_factory=ImuConfig)
    motion_capture: MotionCaptureConfig = dataclasses.field(default_factory=MotionCaptureConfig)
    ekf: EkfConfig = dataclasses.field(default_factory=EkfConfig)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> Self:
        require_choice("mode", self.mode, ESTIMATION_MODES)
        if self.mode == "ekf":
            check_sensor_timing(self.imu, self.motion_capture, self.ekf)
        return self
