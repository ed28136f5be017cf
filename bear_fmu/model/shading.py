"""Shading of a window's diffuse sky by shading surfaces (overhangs, fins, neighbours), from their geometry.

EnergyPlus shades the three parts of Perez's sky apart (its isotropic sky and horizon shading ratios, and the
sunlit fraction for the circumsolar part): a window under an overhang loses part of its isotropic sky and of
its horizon band, not only of its beam. Here the two diffuse ratios come from rays cast from points spread
over the window to a grid of sky directions, each direction weighted by the irradiance it brings to the window
(cosine of incidence times solid angle); a ray that meets a shading polygon is blocked (from either side, as
EnergyPlus's shading surfaces cast shadows both ways).

Coordinates: EnergyPlus's world coordinates in m (x east, y north, z up); a polygon is a (k, 3) array of its
vertices, counter-clockwise seen from outside (EnergyPlus's order), so a window's normal points out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .exterior import area_vector

ALTITUDES = 12  # sky bands of 7.5 degrees
AZIMUTHS = 48  # directions a band, 7.5 degrees apart
POINTS = 8  # sample points along each side of a window
_LIFT = 1e-6  # m: rays start this far out of the window's plane, clear of the wall the window sits in


@dataclass(frozen=True)
class SkyShading:
    """Shares of a window's unshaded diffuse irradiance that reach it: of the isotropic sky, and of the horizon
    band (Perez's horizon brightening, seen at the horizon's directions)."""

    isotropic: float
    horizon: float


def _normal(polygon: np.ndarray) -> np.ndarray:
    """Unit normal of a planar polygon (out of a counter-clockwise face)."""
    n = area_vector(polygon)
    length = np.linalg.norm(n)
    if length == 0.0:
        raise ValueError(f"a polygon of no area: {polygon.tolist()}")
    return n / length


def _plane_basis(polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(normal, u, v): the polygon's unit normal and two unit vectors spanning its plane."""
    n = _normal(polygon)
    u = polygon[1] - polygon[0]
    u = u - (u @ n) * n
    u = u / np.linalg.norm(u)
    return n, u, np.cross(n, u)


def _inside(x: np.ndarray, y: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Whether the points (x, y), arrays of one shape, lie inside the 2-D polygon `corners` (k, 2): crossing rule."""
    inside = np.zeros(np.shape(x), dtype=bool)
    for (x1, y1), (x2, y2) in zip(corners, np.roll(corners, -1, axis=0)):
        if y1 == y2:
            continue
        crosses = (y1 > y) != (y2 > y)
        at = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
        inside ^= crosses & (x < at)
    return inside


def window_points(window: np.ndarray, per_side: int = POINTS) -> np.ndarray:
    """Points (P, 3) spread over a window: the centres of a per_side x per_side grid over its extent that fall inside
    it, lifted just off its plane along its normal."""
    window = np.asarray(window, dtype=float)
    n, u, v = _plane_basis(window)
    local = (window - window[0]) @ np.column_stack([u, v])
    lo, hi = local.min(axis=0), local.max(axis=0)
    s = (np.arange(per_side) + 0.5) / per_side
    gx, gy = np.meshgrid(lo[0] + s * (hi[0] - lo[0]), lo[1] + s * (hi[1] - lo[1]), indexing="ij")
    keep = _inside(gx, gy, local)
    if not keep.any():
        raise ValueError(f"no sample point falls inside the window {window.tolist()}")
    return window[0] + np.outer(gx[keep], u) + np.outer(gy[keep], v) + _LIFT * n


def unshaded_share(points: np.ndarray, directions: np.ndarray, shades: Sequence[np.ndarray]) -> np.ndarray:
    """Per direction (D, 3 unit vectors towards the sky), the share of the points (P, 3) whose ray meets no shade."""
    blocked = np.zeros((len(points), len(directions)), dtype=bool)
    for shade in shades:
        shade = np.asarray(shade, dtype=float)
        n, u, v = _plane_basis(shade)
        corners = (shade - shade[0]) @ np.column_stack([u, v])
        facing = directions @ n  # (D,)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((shade[0] - points) @ n)[:, None] / facing[None, :]  # (P, D): distance along each ray
        ahead = np.isfinite(t) & (t > 0.0)
        if not ahead.any():
            continue
        hit = points[:, None, :] + np.where(ahead, t, 0.0)[:, :, None] * directions[None, :, :] - shade[0]
        blocked |= ahead & _inside(hit @ u, hit @ v, corners)
    return 1.0 - blocked.mean(axis=0)


def _sky_directions() -> tuple[np.ndarray, np.ndarray]:
    """Directions at the centres of the sky grid (ALTITUDES x AZIMUTHS, 3) and their altitudes (radians)."""
    altitude = (np.arange(ALTITUDES) + 0.5) * (np.pi / 2) / ALTITUDES
    azimuth = (np.arange(AZIMUTHS) + 0.5) * 2 * np.pi / AZIMUTHS  # clockwise from north
    alt, az = np.meshgrid(altitude, azimuth, indexing="ij")
    return np.stack([np.cos(alt) * np.sin(az), np.cos(alt) * np.cos(az), np.sin(alt)], axis=-1), alt


def sky_shading(window: np.ndarray, shades: Sequence[np.ndarray]) -> SkyShading:
    """The window's isotropic sky and horizon shading ratios under these shading polygons (1: unshaded)."""
    window = np.asarray(window, dtype=float)
    if not shades:
        return SkyShading(1.0, 1.0)
    normal = _normal(window)
    points = window_points(window)
    directions, altitude = _sky_directions()
    # Irradiance from a sky element on the window: its radiance (uniform) x cos(incidence) x its solid angle.
    weight = np.maximum(directions @ normal, 0.0) * np.cos(altitude)
    seen = weight > 0.0
    share = np.ones(weight.shape)
    share[seen] = unshaded_share(points, directions[seen], shades)
    isotropic = float((weight * share).sum() / weight.sum()) if weight.sum() > 0.0 else 1.0
    # The horizon band: the lowest band's directions, weighted by incidence alone (a band of no height).
    band = np.maximum(directions[0] @ normal, 0.0)
    horizon = float((band * share[0]).sum() / band.sum()) if band.sum() > 0.0 else 1.0
    return SkyShading(isotropic, horizon)

