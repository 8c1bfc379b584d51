"""Geometry of a body-fixed lamp over the ground plane z = 0 (plain NumPy, vectorised).

The beam axis in the body frame (x forward, y left, z up) is a_b = [sin β, 0, −cos β], −z_body
tilted forward by the mounting angle β. With R = Rz(ψ)Ry(θ)Rx(φ) the world axis is a = R a_b and
its off-nadir angle γ has cos γ = −a_z = sin θ sin β + cos θ cos φ cos β (yaw-free). The spot
is the ray–plane intersection p + (h / cos γ) a; a point source of intensity I0 gives the
horizontal ground there E = I0 cos γ / (h / cos γ)² = I0 cos³γ / h², so E ≥ E0 is the height bound
h ≤ sqrt(I0/E0)·cos^{3/2}γ. Used by the ``Lamp`` system and by the MPC's linearised constraints.
"""

from __future__ import annotations

import numpy as np

#: Below this cos γ (γ > 85°) the spot is treated as lost beyond the horizon.
MIN_COS_OFF_NADIR = float(np.cos(np.radians(85.0)))


def cos_off_nadir(phi: np.ndarray, theta: np.ndarray, tilt: float) -> np.ndarray:
    """cos γ of the beam axis for roll φ, pitch θ and mounting tilt β (all rad)."""
    return np.sin(theta) * np.sin(tilt) + np.cos(theta) * np.cos(phi) * np.cos(tilt)


def height_bound_m(intensity_cd: float, min_lx: float, cos_gamma: np.ndarray) -> np.ndarray:
    """Largest height at which the spot still gets ``min_lx``: sqrt(I0/E0)·cos^{3/2}γ (m)."""
    c = np.clip(cos_gamma, 0.0, 1.0)
    return np.sqrt(intensity_cd / min_lx) * c**1.5


def illuminance_lx(intensity_cd: float, cos_gamma: np.ndarray, height_m: np.ndarray) -> np.ndarray:
    """E = I0 cos³γ / h² at the spot (lx); 0 where the beam misses the ground."""
    c = np.asarray(cos_gamma, dtype=float)
    h = np.asarray(height_m, dtype=float)
    ok = (c > MIN_COS_OFF_NADIR) & (h > 0)
    return np.where(ok, intensity_cd * np.clip(c, 0, 1) ** 3 / np.where(ok, h, 1.0) ** 2, 0.0)


def beam_axis_world(
    phi: np.ndarray | float, theta: np.ndarray | float, psi: np.ndarray | float, tilt: float
) -> tuple[np.ndarray, np.ndarray]:
    """World beam axis a (…×3) and its derivatives ∂a/∂(φ, θ, ψ) (…×3×3, column j = ∂/∂η_j)."""
    sf, cf = np.sin(phi), np.cos(phi)
    st, ct = np.sin(theta), np.cos(theta)
    sp, cp = np.sin(psi), np.cos(psi)
    sb, cb = np.sin(tilt), np.cos(tilt)
    ax = sb * cp * ct - cb * (cp * st * cf + sp * sf)
    ay = sb * sp * ct - cb * (sp * st * cf - cp * sf)
    az = -sb * st - cb * ct * cf
    a = np.stack([ax, ay, az], axis=-1)
    d = np.empty(np.shape(ax) + (3, 3))
    d[..., 0, 0] = cb * (cp * st * sf - sp * cf)
    d[..., 0, 1] = -sb * cp * st - cb * cp * ct * cf
    d[..., 0, 2] = -ay
    d[..., 1, 0] = cb * (sp * st * sf + cp * cf)
    d[..., 1, 1] = -sb * sp * st - cb * sp * ct * cf
    d[..., 1, 2] = ax
    d[..., 2, 0] = cb * ct * sf
    d[..., 2, 1] = -sb * ct + cb * st * cf
    d[..., 2, 2] = 0.0
    return a, d


def spot_and_jacobian(states: np.ndarray, tilt: float) -> tuple[np.ndarray, np.ndarray]:
    """Spot centre (N×2) and ∂spot/∂χ (N×2×12) for states χ (N×12), cos γ clamped at 85°."""
    x, y, z = states[:, 0], states[:, 2], states[:, 4]
    a, da = beam_axis_world(states[:, 6], states[:, 8], states[:, 10], tilt)
    c = np.maximum(-a[:, 2], MIN_COS_OFF_NADIR)
    dc = -da[:, 2, :]
    spot = np.column_stack([x + z * a[:, 0] / c, y + z * a[:, 1] / c])
    jac = np.zeros((len(states), 2, 12))
    jac[:, 0, 0] = 1.0
    jac[:, 1, 2] = 1.0
    for i in range(2):
        jac[:, i, 4] = a[:, i] / c
        deta = z[:, None] * (da[:, i, :] * c[:, None] - a[:, i, None] * dc) / c[:, None] ** 2
        jac[:, i, [6, 8, 10]] = deta
    return spot, jac


def height_margin_and_gradient(
    states: np.ndarray, intensity_cd: float, min_lx: float, tilt: float
) -> tuple[np.ndarray, np.ndarray]:
    """g = h − sqrt(I0/E0)·cos^{3/2}γ (≤ 0 ⟺ E ≥ E0) per state (N) and ∂g/∂χ (N×12)."""
    phi, theta = states[:, 6], states[:, 8]
    c = np.maximum(cos_off_nadir(phi, theta, tilt), MIN_COS_OFF_NADIR)
    k = np.sqrt(intensity_cd / min_lx)
    g = states[:, 4] - k * c**1.5
    dc_dphi = -np.cos(theta) * np.sin(phi) * np.cos(tilt)
    dc_dtheta = np.cos(theta) * np.sin(tilt) - np.sin(theta) * np.cos(phi) * np.cos(tilt)
    grad = np.zeros((len(states), 12))
    grad[:, 4] = 1.0
    grad[:, 6] = -1.5 * k * np.sqrt(c) * dc_dphi
    grad[:, 8] = -1.5 * k * np.sqrt(c) * dc_dtheta
    return g, grad


def lit_ellipse(
    position: np.ndarray, axis: np.ndarray, half_angle: float
) -> tuple[np.ndarray, bool]:
    """Ellipse where the beam cone meets z = 0: [cx, cy, semi-major, semi-minor, azimuth], valid.

    For height h, off-nadir γ and half-angle α, with A = cos²α − sin²γ > 0 (cone edge below the
    horizon): centre offset h sinγ cosγ / A along the axis azimuth, semi-axes h sinα cosα / A
    (along it) and h sinα / sqrt(A). Invalid (zeros) when the far edge reaches the horizon.
    """
    h = float(position[2])
    c = float(-axis[2])
    s = float(np.sqrt(max(0.0, 1.0 - c * c)))
    area = np.cos(half_angle) ** 2 - s * s
    if h <= 0 or c <= MIN_COS_OFF_NADIR or area <= 1e-9:
        return np.zeros(5), False
    azimuth = float(np.arctan2(axis[1], axis[0])) if s > 1e-12 else 0.0
    offset = h * s * c / area
    centre = np.asarray(position[:2], dtype=float) + offset * np.array(
        [np.cos(azimuth), np.sin(azimuth)]
    )
    semi_major = h * np.sin(half_angle) * np.cos(half_angle) / area
    semi_minor = h * np.sin(half_angle) / np.sqrt(area)
    return np.array([centre[0], centre[1], semi_major, semi_minor, azimuth]), True
