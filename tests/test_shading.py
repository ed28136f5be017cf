"""Shading of a window's sky by shading polygons, against closed forms for a long overhang and a long fin."""

from __future__ import annotations

import numpy as np
import pytest

from bear_fmu.model.shading import SkyShading, sky_shading, unshaded_share, window_points

# A south window 2 m wide and 1 m tall in the plane y = 0 (counter-clockwise seen from the south: normal -y).
WINDOW = np.array([[2.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])


def _overhang(height: float, depth: float, half_length: float = 200.0) -> np.ndarray:
    """A horizontal overhang at z = height from the wall out to y = -depth, far longer than the window."""
    return np.array([[-half_length, 0.0, height], [half_length, 0.0, height], [half_length, -depth, height],
                     [-half_length, -depth, height]])


def test_a_long_overhang_leaves_the_isotropic_sky_of_the_closed_form():
    """Below an endless overhang of depth D, a point h under its edge sees the sky of profile angles up to
    atan(h / D): sin of it of a vertical wall's sky; over the window's heights h in [a, b] that averages to
    (sqrt(b^2 + D^2) - sqrt(a^2 + D^2)) / (b - a)."""
    for height, depth in [(1.5, 1.0), (1.2, 0.5), (3.0, 2.0)]:
        a, b = height - 1.0, height
        exact = (np.hypot(b, depth) - np.hypot(a, depth)) / (b - a)
        got = sky_shading(WINDOW, [_overhang(height, depth)])
        assert got.isotropic == pytest.approx(exact, abs=0.01)
        assert got.horizon > 0.95  # the horizon in front stays open; only grazing rays meet the overhang
    behind = _overhang(1.5, 1.0) * [1.0, -1.0, 1.0]  # the same overhang behind the wall: out of the window's sky
    assert sky_shading(WINDOW, [behind]) == sky_shading(WINDOW, []) == SkyShading(1.0, 1.0)


def test_a_long_fin_beside_the_window_takes_half_its_sky_at_most():
    """An endless fin in the window's plane's normal, at its east edge, deep and tall: it hides every direction
    east of the window's normal from the edge's points and less from the others, so the share lies in (0.5, 1);
    and the horizon loses as much as the sky (the fin is vertical)."""
    fin = np.array([[2.0, 0.0, -100.0], [2.0, 0.0, 100.0], [2.0, -100.0, 100.0], [2.0, -100.0, -100.0]])
    got = sky_shading(WINDOW, [fin])
    assert 0.5 < got.isotropic < 0.75 and got.horizon == pytest.approx(got.isotropic, abs=0.05)


def test_the_sun_lights_the_window_below_the_overhang_s_shadow_line():
    """The sun square to the window at altitude alpha: the overhang's shadow reaches D tan(alpha) below it, and the
    rays from the points under that line (the share `sky_shading` counts per direction) meet the overhang."""
    points = window_points(WINDOW)
    for altitude in (20.0, 45.0, 60.0):
        alt = np.radians(altitude)
        sun = np.array([[0.0, -np.cos(alt), np.sin(alt)]])
        shadow = 1.0 * np.tan(alt)  # depth 1 m
        exact = np.clip((1.5 - shadow) / 1.0, 0.0, 1.0)  # window from 0.5 to 1.5 m below the overhang
        assert unshaded_share(points, sun, [_overhang(1.5, 1.0)])[0] == pytest.approx(exact, abs=1 / 8)


def test_window_points_cover_the_window_and_bad_polygons_are_refused():
    points = window_points(WINDOW)
    assert points.shape == (64, 3)
    assert points[:, 0].min() > 0 and points[:, 0].max() < 2 and points[:, 2].min() > 0 and points[:, 2].max() < 1
    assert np.all(points[:, 1] < 0)  # lifted out of the wall, towards the sky the window faces
    with pytest.raises(ValueError, match="no area"):
        sky_shading(np.zeros((4, 3)), [_overhang(1.5, 1.0)])
