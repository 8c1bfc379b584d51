"""Lamp and beam geometry against hand-computed cases."""

import math

import numpy as np
import pytest

from tiltquad_drake.core.errors import ConfigError
from tiltquad_drake.illumination.beam import (
    beam_axis_world,
    height_margin_and_gradient,
    lit_ellipse,
    spot_and_jacobian,
)
from tiltquad_drake.illumination.params import LampParams
from tiltquad_drake.illumination.systems.lamp import Lamp
from tiltquad_drake.illumination.systems.plant import hover_state

I0 = 10000.0


def evaluate(tilt_deg, state, vehicle_pose=(0.0, 0.0, 0.0, 0.0)):
    lamp = Lamp(LampParams(mounting_tilt_deg=tilt_deg))
    ctx = lamp.CreateDefaultContext()
    lamp.GetInputPort("state").FixValue(ctx, state)
    lamp.GetInputPort("vehicle_pose").FixValue(ctx, list(vehicle_pose))
    return {
        name: lamp.GetOutputPort(name).Eval(ctx)
        for name in ("spot", "spot_offset", "illuminance", "off_nadir_angle", "lit_ellipse")
    }


def test_level_hover_straight_down():
    out = evaluate(0.0, hover_state([1.0, 2.0, 5.0], 0.4))
    np.testing.assert_allclose(out["spot"], [1.0, 2.0, 0.0], atol=1e-12)
    assert out["illuminance"][0] == pytest.approx(I0 / 25.0)  # 400 lx
    assert out["off_nadir_angle"][0] == pytest.approx(0.0, abs=1e-7)
    cx, cy, a, b, _, valid = out["lit_ellipse"]
    assert valid == 1.0 and (cx, cy) == pytest.approx((1.0, 2.0))
    assert a == pytest.approx(5 * math.tan(math.radians(6))) and b == pytest.approx(a)


def test_tilted_beam_level_hover():
    out = evaluate(20.0, hover_state([0.0, 0.0, 5.0], 0.0))
    assert out["spot"][0] == pytest.approx(5 * math.tan(math.radians(20)))  # 1.820 m ahead
    assert out["illuminance"][0] == pytest.approx(400 * math.cos(math.radians(20)) ** 3)  # 331.9
    near, far = (5 * math.tan(math.radians(20 + s * 6)) for s in (-1, 1))
    cx, cy, a, _, azimuth, _ = out["lit_ellipse"]
    assert cx == pytest.approx((near + far) / 2) and a == pytest.approx((far - near) / 2)
    assert cy == pytest.approx(0.0) and azimuth == pytest.approx(0.0)


def test_spot_on_the_vehicle_heading():
    pose = (0.0, 0.0, 0.0, math.pi / 2)
    out = evaluate(20.0, hover_state([0.0, 0.0, 5.0], math.pi / 2), pose)
    np.testing.assert_allclose(
        out["spot_offset"], [5 * math.tan(math.radians(20)), 0.0], atol=1e-12
    )
    # nose down by the mounting tilt: the beam is vertical again, spot under the drone
    x = hover_state([0.0, 0.0, 5.0], math.pi / 2)
    x[8] = math.radians(20)
    out = evaluate(20.0, x, pose)
    np.testing.assert_allclose(out["spot_offset"], [0.0, 0.0], atol=1e-12)
    assert out["illuminance"][0] == pytest.approx(400.0)


def test_roll_moves_the_spot_left_and_dims_it():
    x = hover_state([0.0, 0.0, 5.0])
    x[6] = math.radians(30)
    out = evaluate(0.0, x)
    assert out["spot"][1] == pytest.approx(5 * math.tan(math.radians(30)))
    assert out["illuminance"][0] == pytest.approx(400 * math.cos(math.radians(30)) ** 3)


def test_beam_above_horizon_stays_finite():
    x = hover_state([0.0, 0.0, 5.0])
    x[6] = math.radians(100)
    out = evaluate(0.0, x)
    assert out["illuminance"][0] == 0.0 and out["lit_ellipse"][5] == 0.0
    assert np.all(np.isfinite(out["spot"]))


def test_ellipse_contains_the_cone_edge():
    position = np.array([0.5, -1.0, 4.0])
    axis, _ = beam_axis_world(0.2, -0.3, 1.1, math.radians(15))
    alpha = math.radians(6)
    (cx, cy, a, b, az), valid = lit_ellipse(position, axis, alpha)
    assert valid
    u = np.cross(axis, [0.0, 0.0, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    for phase in np.linspace(0, 2 * math.pi, 13):
        ray = math.cos(alpha) * axis + math.sin(alpha) * (math.cos(phase) * u + math.sin(phase) * v)
        hit = position + (position[2] / -ray[2]) * ray
        dx, dy = hit[0] - cx, hit[1] - cy
        along = dx * math.cos(az) + dy * math.sin(az)
        across = -dx * math.sin(az) + dy * math.cos(az)
        assert (along / a) ** 2 + (across / b) ** 2 == pytest.approx(1.0, abs=1e-9)


def test_jacobians_match_finite_differences():
    rng = np.random.default_rng(1)
    states = hover_state([1, 2, 4.5], 0.8) + rng.normal(size=(3, 12)) * 0.3
    tilt = math.radians(20)
    spot, jac = spot_and_jacobian(states, tilt)
    g, grad = height_margin_and_gradient(states, I0, 250.0, tilt)
    h = 1e-6
    for j in range(12):
        e = np.zeros(12)
        e[j] = h
        sp, _ = spot_and_jacobian(states + e, tilt)
        sm, _ = spot_and_jacobian(states - e, tilt)
        np.testing.assert_allclose(jac[:, :, j], (sp - sm) / (2 * h), atol=1e-6)
        gp, _ = height_margin_and_gradient(states + e, I0, 250.0, tilt)
        gm, _ = height_margin_and_gradient(states - e, I0, 250.0, tilt)
        np.testing.assert_allclose(grad[:, j], (gp - gm) / (2 * h), atol=1e-6)


def test_lamp_validation():
    with pytest.raises(ConfigError, match="lamp.mounting_tilt_deg"):
        LampParams(mounting_tilt_deg=86.0).validate()
    with pytest.raises(ConfigError, match="lamp.intensity_cd"):
        LampParams(intensity_cd=0.0).validate()
    lamp = Lamp(LampParams())
    ctx = lamp.CreateDefaultContext()
    lamp.GetInputPort("state").FixValue(ctx, np.full(12, np.nan))
    lamp.GetInputPort("vehicle_pose").FixValue(ctx, np.zeros(4))
    with pytest.raises(ConfigError, match="'state' is not finite"):
        lamp.GetOutputPort("illuminance").Eval(ctx)
