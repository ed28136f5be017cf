"""Exterior boundary physics of the envelope: TARP's and DOE-2's forced convection, EnergyPlus's wind profile, the
sky deficit.

Pure functions (numpy and math only); `bear_fmu.energyplus.envelope` reads their inputs from a model and its run.
"""

from __future__ import annotations

import math

import numpy as np

from bear_fmu.model.envelope import SIGMA, SPARROW, T_MEAN_K, natural_convection

# TARP's roughness multipliers R_f of forced convection, by EnergyPlus's material roughness.
ROUGHNESS = {"veryrough": 2.17, "rough": 1.67, "mediumrough": 1.52, "mediumsmooth": 1.13, "smooth": 1.11,
             "verysmooth": 1.0}


def area_vector(points: np.ndarray) -> np.ndarray:
    """A planar polygon's area (m2) times its unit normal, out of the face its vertices (k, 3) run
    counter-clockwise around: half the sum of p_i x p_(i+1) (Newell's)."""
    return 0.5 * np.cross(points, np.roll(points, -1, axis=0)).sum(axis=0)


def polygon(points: np.ndarray) -> tuple[float, float]:
    """Area (m2) and perimeter (m) of a planar polygon, vertices (k, 3) in order."""
    following = np.roll(points, -1, axis=0)
    return float(np.linalg.norm(area_vector(points))), float(np.linalg.norm(following - points, axis=1).sum())


def tarp_forced(roughness: float, perimeter: float, area: float) -> float:
    """TARP's forced convection coefficient per sqrt(m/s) of the wind at the face, 2.537 R_f sqrt(P / A) in
    W/m2K (m/s)^-1/2, P (m) and A (m2) the perimeter and gross area of the (base) surface."""
    return SPARROW * roughness * math.sqrt(perimeter / area)


# DOE-2's forced convection a v^b (EnergyPlus's DOE-2 exterior algorithm): (a, b) on windward, leeward faces.
DOE2_WINDWARD = (3.26, 0.89)
DOE2_LEEWARD = (3.55, 0.617)


def doe2_convection(roughness: float, wind_speed: float, up: float) -> float:
    """DOE-2's exterior convection (W/m2K) at a face's local wind speed (m/s), the mean of its windward and
    leeward values: h_n + R_f (sqrt(h_n^2 + (a v^b)^2) - h_n), h_n TARP's natural convection at 1 K for a face
    whose outward normal has vertical component `up`, R_f the roughness multiplier."""
    h_n = float(natural_convection(np.array(1.0), np.array(up)))
    glass = [math.hypot(h_n, a * max(wind_speed, 0.0) ** b) for a, b in (DOE2_WINDWARD, DOE2_LEEWARD)]
    return h_n + roughness * (0.5 * sum(glass) - h_n)


def doe2_film(roughness: float, wind_speed: float, emissivity: float, up: float) -> float:
    """External surface resistance in m2K/W under DOE-2: its convection at the mean wind plus the linearised
    long-wave coefficient (as `outside_film`, which takes ISO 6946's convection instead)."""
    return 1.0 / (doe2_convection(roughness, wind_speed, up) + 4.0 * emissivity * SIGMA * T_MEAN_K ** 3)


def station_factor(sensor_height: float, exponent: float, boundary_layer: float) -> float:
    """(d_met / z_met)^a_met: the weather station's part of EnergyPlus's wind at height z (heights in m)."""
    return (boundary_layer / sensor_height) ** exponent


def wind_profile(factor: float, exponent: float, boundary_layer: float, height: float) -> float:
    """v_z / v_met = factor (z / d)^a at a height (m; below ground: 0), the site's exponent and boundary layer."""
    return factor * (max(height, 0.0) / boundary_layer) ** exponent


def forced_at_height(coefficient: float, profile: float) -> float:
    """A face's forced convection per sqrt(m/s) of the weather file's wind: the coefficient times sqrt(v_z / v_met)."""
    return coefficient * math.sqrt(profile)


def sky_deficit(t_out: np.ndarray, t_sky: np.ndarray) -> np.ndarray:
    """The long-wave sky deficit sigma (T_out^4 - T_sky^4) in W/m2, temperatures in degC."""
    return SIGMA * ((t_out + 273.15) ** 4 - (t_sky + 273.15) ** 4)
