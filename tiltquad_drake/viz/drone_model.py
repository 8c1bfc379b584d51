"""A tilting quadrotor drawn from Drake primitives, and the rotor transforms that tilt it.

Geometry read from the allocation matrix G_q(α) of the report's eq. (4) (thrust along −z of each
rotor frame, body frame FLU/ENU-like with z up):

- Arm positions, from the lever-arm terms l c_f c_i of the torque rows: τ_y = +l c_f c_1 u_1 puts
  rotor 1 on +x (τ = r × f with f_z = −c_f c_1 u_1 needs r_x = +l); τ_x = −l c_f c_2 u_2 puts
  rotor 2 on +y; τ_y = −l c_f c_3 u_3 puts rotor 3 on −x; τ_x = +l c_f c_4 u_4 puts rotor 4 on −y.
- Tilt axes, from the force rows: rotor i's thrust direction is R(t_i, α_i)·(0, 0, −1). In the
  default ``rigid`` layout (``TiltQuadParams.allocation_layout``) the directions are
  (0, s_1, −c_1), (s_2, 0, −c_2), (0, −s_3, −c_3), (−s_4, 0, −c_4): t_i is the outward arm
  vector e_i for rotors 1 and 3 and the inward one −e_i for rotors 2 and 4, the layout whose
  torque rows are exactly r × f plus the rotor drag. The report's ``printed`` eq. (4) has
  (−s_2, 0, −c_2) and (s_4, 0, −c_4) instead (t_i = e_i on every arm), which no rigid layout
  matches (``docs/corrections.md``, R6); :func:`rotor_transforms` draws either.
  Hovering needs f_z = +m g, hence α_i ≈ ±π (the rotor frame flipped): the disc is drawn with a
  hub on its thrust side so the flip and the tilt are both visible.

Scene layout under the drone's ``path``: ``body``, ``arm_1..4``, ``rotor_1..4/{disc,hub}``.
The caller sets the drone pose at ``path`` and each rotor's :func:`rotor_transforms` at
``path/rotor_i``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.geometry import Box, Cylinder, Meshcat, Rgba
from pydrake.math import RigidTransform, RotationMatrix

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.core.quaternion import rotation_matrix
from tiltquad_drake.core.validation import require_positive

ARM_DIRECTIONS = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
"""Outward unit vector of arm i (rows, body frame): rotor 1 on +x, 2 on +y, 3 on −x, 4 on −y."""

#: Sign of rotor i's tilt axis along its outward arm vector, per allocation layout.
TILT_AXIS_SIGNS = {"rigid": (1.0, -1.0, 1.0, -1.0), "printed": (1.0, 1.0, 1.0, 1.0)}

ROTOR_NAMES = ("rotor_1", "rotor_2", "rotor_3", "rotor_4")
ARM_NAMES = ("arm_1", "arm_2", "arm_3", "arm_4")


@dataclasses.dataclass(frozen=True)
class DroneLook:
    """Sizes (m) and colours of the drawn drone; defaults to the report's vehicle (l, ρ).

    ``arm_length_m`` l is the body-centre-to-rotor distance, ``rotor_radius_m`` ρ the disc
    radius. The illumination scenario's conventional quadrotor reuses this with its own l.
    """

    arm_length_m: float = 0.45
    rotor_radius_m: float = 0.14
    body_size_m: tuple[float, float, float] = (0.16, 0.16, 0.07)
    arm_radius_m: float = 0.012
    disc_thickness_m: float = 0.008
    hub_radius_m: float = 0.02
    hub_length_m: float = 0.05
    body_rgba: tuple[float, float, float, float] = (0.15, 0.25, 0.45, 1.0)
    arm_rgba: tuple[float, float, float, float] = (0.25, 0.25, 0.28, 1.0)
    disc_rgba: tuple[float, float, float, float] = (0.2, 0.75, 0.95, 0.55)
    hub_rgba: tuple[float, float, float, float] = (0.95, 0.6, 0.1, 1.0)

    def __post_init__(self) -> None:
        for name in (
            "arm_length_m",
            "rotor_radius_m",
            "arm_radius_m",
            "disc_thickness_m",
            "hub_radius_m",
            "hub_length_m",
        ):
            require_positive(f"DroneLook.{name}", getattr(self, name))
        if len(self.body_size_m) != 3 or min(self.body_size_m) <= 0:
            raise ConfigError(
                f"DroneLook.body_size_m must be 3 positive sizes, got {self.body_size_m}"
            )

    def tinted(self, rgba: tuple[float, float, float, float]) -> DroneLook:
        """The same drone with every part in one colour (discs keep their transparency)."""
        disc = (*rgba[:3], self.disc_rgba[3])
        return dataclasses.replace(
            self, body_rgba=rgba, arm_rgba=rgba, disc_rgba=disc, hub_rgba=rgba
        )


def rotor_transforms(
    tilt_angles_rad: Sequence[float] | np.ndarray,
    arm_length_m: float = 0.45,
    layout: str = "rigid",
) -> list[RigidTransform]:
    """Pose X_BR_i of each rotor frame in the body frame for tilt angles α (rad, 4 values).

    Origin at l·e_i, rotation R(t_i, α_i) about the tilt axis t_i = ±e_i of ``layout``
    (:data:`TILT_AXIS_SIGNS`: the allocation layout of the run); thrust along −z_R.
    """
    alpha = np.asarray(tilt_angles_rad, dtype=float)
    if alpha.shape != (4,) or not np.all(np.isfinite(alpha)):
        raise ConfigError(f"tilt_angles_rad must be 4 finite angles (rad), got {alpha!r}")
    if layout not in TILT_AXIS_SIGNS:
        raise ConfigError(f"layout must be one of {list(TILT_AXIS_SIGNS)}, got {layout!r}")
    return [
        RigidTransform(RotationMatrix(AngleAxis(float(a), sign * e)), arm_length_m * e)
        for a, e, sign in zip(alpha, ARM_DIRECTIONS, TILT_AXIS_SIGNS[layout], strict=True)
    ]


def body_pose(state: Sequence[float] | np.ndarray) -> RigidTransform:
    """World pose X_WB from a 13-state [p (m), v, q = [w, x, y, z], ω]; q is normalised."""
    x = np.asarray(state, dtype=float)
    if x.shape[0] < 10:
        raise ConfigError(f"state must hold at least p and q (10 values), got shape {x.shape}")
    q = x[6:10]
    norm = float(np.linalg.norm(q))
    if not np.isfinite(norm) or norm < 1e-9:
        q, norm = np.array([1.0, 0.0, 0.0, 0.0]), 1.0
    return RigidTransform(RotationMatrix(rotation_matrix(q / norm)), x[0:3])


def _rgba(values: tuple[float, float, float, float]) -> Rgba:
    return Rgba(*values)


def add_drone(meshcat: Meshcat, path: str, look: DroneLook | None = None) -> list[str]:
    """Create the drone's parts under ``path`` (pose identity, rotors untilted); return the part
    paths. Arms are cylinders from the body centre to each rotor."""
    look = look or DroneLook()
    l = look.arm_length_m  # noqa: E741 - the report's symbol
    parts = [f"{path}/body"]
    meshcat.SetObject(parts[0], Box(*look.body_size_m), _rgba(look.body_rgba))
    for name, e in zip(ARM_NAMES, ARM_DIRECTIONS, strict=True):
        arm = f"{path}/{name}"
        meshcat.SetObject(arm, Cylinder(look.arm_radius_m, l), _rgba(look.arm_rgba))
        # A Cylinder's axis is z: turn it onto the arm and centre it halfway out.
        R = RotationMatrix.MakeFromOneVector(e, 2)
        meshcat.SetTransform(arm, RigidTransform(R, 0.5 * l * e))
        parts.append(arm)
    for name, X in zip(ROTOR_NAMES, rotor_transforms(np.zeros(4), l), strict=True):
        rotor = f"{path}/{name}"
        meshcat.SetObject(
            f"{rotor}/disc",
            Cylinder(look.rotor_radius_m, look.disc_thickness_m),
            _rgba(look.disc_rgba),
        )
        meshcat.SetObject(
            f"{rotor}/hub", Cylinder(look.hub_radius_m, look.hub_length_m), _rgba(look.hub_rgba)
        )
        # The hub sticks out on the thrust side (−z of the rotor frame).
        meshcat.SetTransform(f"{rotor}/hub", RigidTransform([0.0, 0.0, -0.5 * look.hub_length_m]))
        meshcat.SetTransform(rotor, X)
        parts += [f"{rotor}/disc", f"{rotor}/hub"]
    return parts
