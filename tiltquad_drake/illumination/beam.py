"""Geometry of a body-fixed lamp over the ground plane z = 0 (plain NumPy, vectorised).

The beam axis in the body frame (x forward, y left, z up) is a_b = [sin β, 0, −cos β], −z_body
tilted forward by the mounting angle β. With R = Rz(ψ)Ry(θ)Rx(φ) the world axis is a = R a_b and
its off-nadir angle γ has cos γ = −a_z = sin θ sin β + cos θ cos φ cos β (yaw-free). The spot
is the ray–plane intersection p + (h / cos γ) a; a point source of intensity I0 gives the
horizontal ground there E = I0 cos γ / (h / cos γ)² = I0 cos³γ / h², so E ≥ E0 is the height bound
h ≤ sqrt(I0/E0)·cos^{3/2}γ. Used by the ``Lamp`` system and by the MPC's linearised constraints.

The lit footprint. The beam is the cone of half-angle α about a. A ray at angle ϑ from nadir
lights the ground with E = I0 cos³ϑ / h², which falls as ϑ grows, and over the cone's boundary
ϑ runs from |γ − α| to γ + α. So the worst-lit point of the footprint is where the edge ray at
γ + α (in the vertical plane of the axis, on the side away from nadir) meets the ground,
E_edge = I0 cos³(γ + α) / h², and that point is also the footprint's far edge, at horizontal
distance h tan(γ + α) from the point under the lamp along the axis azimuth û = a_xy / ‖a_xy‖:
F = p_xy + h tan(γ + α) û. These are the paper's I0 cos³(θ + α)/z² ≥ E0 and z tan(θ + α) + offset
≤ l_d,max, with the pitch θ replaced by the off-nadir angle γ of the lamp axis (roll, pitch and
mounting tilt together).

Derivatives used by the MPC (:func:`edge_margin_and_gradient`, :func:`far_edge_and_jacobian`).
With c = cos γ = −a_z and s = sin γ = ‖a_xy‖ (a is a unit vector), and ∂ the derivative with
respect to (φ, θ, ψ) from :func:`beam_axis_world`:

- ∂c = −∂a_z, ∂s = û·∂a_xy, and ∂γ = c ∂s − s ∂c (from γ = atan2(s, c), s² + c² = 1);
- the edge margin g = h − sqrt(I0/E0)·cos^{3/2}(γ + α) (≤ 0 ⟺ E_edge ≥ E0): ∂g/∂h = 1,
  ∂g/∂η = (3/2) sqrt(I0/E0) cos^{1/2}(γ + α) sin(γ + α) ∂γ;
- ∂û = (∂a_xy − û (û·∂a_xy)) / s, and F: ∂F/∂(x, y) = I, ∂F/∂h = tan(γ + α) û,
  ∂F/∂η = h (sec²(γ + α) ∂γ û + tan(γ + α) ∂û).

γ is not differentiable at nadir (s = 0), where the azimuth is undefined: there ∂s uses the
azimuth of the body x axis and ∂û is evaluated with s no smaller than sin 2° (a bounded
subgradient; the linearisation is then only a local model, which the MPC's margin absorbs).
γ + α is clamped below 85°, like the beam axis (:data:`MIN_COS_OFF_NADIR`).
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


#: Below this sin γ the azimuth derivative ∂û = (…)/s is evaluated at sin γ = this (2°).
MIN_SIN_FOR_AZIMUTH = float(np.sin(np.radians(2.0)))
#: Largest edge angle γ + α used in the constraint model (rad): 85°, as for the axis.
MAX_EDGE_ANGLE = float(np.arccos(MIN_COS_OFF_NADIR))


def edge_angle(cos_gamma: np.ndarray, half_angle: float) -> np.ndarray:
    """γ + α (rad), the angle from nadir of the footprint's worst-lit (far) edge ray."""
    return np.arccos(np.clip(cos_gamma, -1.0, 1.0)) + half_angle


def edge_illuminance_lx(
    intensity_cd: float, cos_gamma: np.ndarray, height_m: np.ndarray, half_angle: float
) -> np.ndarray:
    """E_edge = I0 cos³(γ + α) / h² (lx), the lowest illuminance on the footprint's boundary;
    0 where the edge ray misses the ground (γ + α beyond 85°) or the lamp is below ground."""
    return illuminance_lx(intensity_cd, np.cos(edge_angle(cos_gamma, half_angle)), height_m)


def edge_height_bound_m(
    intensity_cd: float, min_lx: float, cos_gamma: np.ndarray, half_angle: float
) -> np.ndarray:
    """Largest height at which the whole footprint still gets ``min_lx``:
    sqrt(I0/E0)·cos^{3/2}(γ + α) (m)."""
    return height_bound_m(intensity_cd, min_lx, np.cos(edge_angle(cos_gamma, half_angle)))


def _edge_geometry(states: np.ndarray, tilt: float, half_angle: float):
    """Shared pieces of the footprint model for states χ (N×12): the edge angle γ + α (clamped
    at 85°), its derivative ∂γ (N×3 over φ, θ, ψ), the azimuth û (N×2) and ∂û (N×2×3)."""
    a, da = beam_axis_world(states[:, 6], states[:, 8], states[:, 10], tilt)
    axy, daxy = a[:, :2], da[:, :2, :]
    c = -a[:, 2]
    s = np.linalg.norm(axy, axis=1)
    psi = states[:, 10]
    body_x = np.column_stack([np.cos(psi), np.sin(psi)])
    u = np.where(s[:, None] > 1e-12, axy / np.maximum(s, 1e-12)[:, None], body_x)
    ds = np.einsum("ki,kij->kj", u, daxy)
    dgamma = c[:, None] * ds + s[:, None] * da[:, 2, :]  # c ∂s − s ∂c, ∂c = −∂a_z
    beta = np.arctan2(s, c) + half_angle
    clamped = beta > MAX_EDGE_ANGLE
    beta = np.minimum(beta, MAX_EDGE_ANGLE)
    dgamma[clamped] = 0.0
    du = (daxy - u[:, :, None] * ds[:, None, :]) / np.maximum(s, MIN_SIN_FOR_AZIMUTH)[:, None, None]
    return beta, dgamma, u, du


def edge_margin_and_gradient(
    states: np.ndarray, intensity_cd: float, min_lx: float, tilt: float, half_angle: float
) -> tuple[np.ndarray, np.ndarray]:
    """g = h − sqrt(I0/E0)·cos^{3/2}(γ + α) (≤ 0 ⟺ the whole footprint gets ≥ E0) per state
    (N) and ∂g/∂χ (N×12); the derivation is in the module docstring."""
    beta, dgamma, _, _ = _edge_geometry(states, tilt, half_angle)
    k = np.sqrt(intensity_cd / min_lx)
    cb = np.cos(beta)
    g = states[:, 4] - k * cb**1.5
    grad = np.zeros((len(states), 12))
    grad[:, 4] = 1.0
    grad[:, [6, 8, 10]] = (1.5 * k * np.sqrt(cb) * np.sin(beta))[:, None] * dgamma
    return g, grad


def far_edge_and_jacobian(
    states: np.ndarray, tilt: float, half_angle: float
) -> tuple[np.ndarray, np.ndarray]:
    """The footprint's far edge F = p_xy + h tan(γ + α) û (N×2) and ∂F/∂χ (N×2×12), the edge
    angle clamped at 85° (the derivation is in the module docstring)."""
    beta, dgamma, u, du = _edge_geometry(states, tilt, half_angle)
    h = states[:, 4]
    t = np.tan(beta)
    far = states[:, [0, 2]] + (h * t)[:, None] * u
    jac = np.zeros((len(states), 2, 12))
    jac[:, 0, 0] = 1.0
    jac[:, 1, 2] = 1.0
    jac[:, :, 4] = t[:, None] * u
    sec2 = 1.0 + t * t
    deta = h[:, None, None] * (
        (sec2[:, None] * u)[:, :, None] * dgamma[:, None, :] + t[:, None, None] * du
    )
    jac[:, :, [6, 8, 10]] = deta
    return far, jac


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
