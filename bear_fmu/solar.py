"""Solar geometry of a building's surfaces with pvlib: hourly incidence factors per orientation, for the FMU.

For an orientation (azimuth clockwise from north, tilt from horizontal, degrees; EnergyPlus's convention)
and hour k of the year, [k, k+1) h local standard time (the EPW row that holds that hour's irradiance):
- beam: the hour's mean of max(cos theta, 0), theta the angle of incidence (pvlib solar position and
  `irradiance.aoi`), zero while the sun is below the horizon; for glazing weighted by its angular
  transmittance relative to normal incidence, IAM(theta): that of its glass layers (bear_fmu.model.glazing: from
  each layer's normal-incidence values, or for a simple glazing system the simple window model's curves), else,
  where the layers are unknown, physical(theta)^panes (pvlib's Fresnel-and-absorption model of one clear pane);
  the light the glass layers absorb weighted by their summed absorptance relative to normal incidence;
- sky: the hour's plane-of-array sky diffuse per W/m2 of DHI under Perez et al.'s (1990) anisotropic sky, as
  EnergyPlus's (pvlib `irradiance.perez`, all-sites composite coefficients: circumsolar and horizon brightening
  from the hour's DNI and DHI of the weather file and the sun's position); the isotropic view factor in an hour
  without diffuse light. An isotropic sky gives a south wall in Fairbanks two thirds of EnergyPlus's sky diffuse;
- ground: the isotropic view factor times the ground reflectance (pvlib `get_ground_diffuse`);
- for glazing, sky and ground times the hemispherical mean of IAM over the sky and the ground (pvlib
  `iam.marion_integrate`).
Plane-of-array irradiance is then DNI beam + DHI sky + GHI ground, linear in the hour's weather
(bear_fmu.model.gains); the sky factors are those of the weather file's hours.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from bear_fmu.model.envelope import ABSORBED, opaque_key, window_key
from bear_fmu.model.gains import SolarGeometry
from bear_fmu.model.glazing import Pane, Simple, relative_absorptance, relative_transmittance
from bear_fmu.model.shading import SkyShading

YEAR = 2001  # a non-leap year: the TMY calendar
SUBSTEPS = 6  # sun positions averaged per hour
# One pane of clear float glass (pvlib's defaults for the physical IAM: refractive index, extinction, thickness).
GLASS_N, GLASS_K, GLASS_L = 1.526, 4.0, 0.002


def _sun(latitude: float, longitude: float, time_zone: float, n_hours: int) -> tuple[np.ndarray, np.ndarray]:
    """Apparent zenith and azimuth (degrees) at SUBSTEPS points of each hour, shape (n_hours, SUBSTEPS)."""
    import pvlib

    local = pd.Timestamp(f"{YEAR}-01-01") + pd.to_timedelta(
        (np.arange(n_hours)[:, None] + (np.arange(SUBSTEPS)[None, :] + 0.5) / SUBSTEPS).ravel(), unit="h")
    utc = (local - pd.Timedelta(hours=time_zone)).tz_localize("UTC")
    pos = pvlib.solarposition.get_solarposition(utc, latitude, longitude)
    shape = (n_hours, SUBSTEPS)
    return pos["apparent_zenith"].to_numpy().reshape(shape), pos["azimuth"].to_numpy().reshape(shape)


def pane_iam(aoi: np.ndarray | float, panes: int) -> np.ndarray:
    """Angular transmittance (relative to normal incidence) of `panes` clear panes at incidence aoi (degrees)."""
    import pvlib

    return np.asarray(pvlib.iam.physical(aoi, n=GLASS_N, K=GLASS_K, L=GLASS_L), dtype=float) ** panes


def window_iam(panes: int, glass: tuple[Pane, ...], part: str = "", simple: Simple | tuple[()] = ()
               ) -> Callable[[np.ndarray], np.ndarray] | None:
    """A window's angular transmittance (part ABSORBED: its layers' absorptance) relative to normal incidence,
    of the incidence (degrees): its glass layers' where it has them (a simple glazing system's one layer: the
    simple window model's), else `panes` clear panes' transmittance; None for no glass at all (0 panes: the light
    before the glazing)."""
    if not (panes or glass):
        return None
    if glass:
        relative = relative_absorptance if part == ABSORBED else relative_transmittance
        return lambda aoi: relative(glass, aoi, simple or None)
    return lambda aoi: pane_iam(aoi, panes)


def _incidence(zenith: np.ndarray, sun_azimuth: np.ndarray, azimuth: float, tilt: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """(cos+(theta), theta in degrees, at most 90) of one orientation at the sub-hour sun positions: the beam
    factor (zero while the sun is below the horizon) and the incidence an angular transmittance takes."""
    import pvlib

    # pvlib's own beam term (DNI = 1 W/m2): max(cos aoi, 0).
    cos = pvlib.irradiance.beam_component(tilt, azimuth, zenith, sun_azimuth, 1.0)
    aoi = np.minimum(pvlib.irradiance.aoi(tilt, azimuth, zenith, sun_azimuth), 90.0)
    return np.where(zenith < 90.0, cos, 0.0), aoi


def _beam(incidence: tuple[np.ndarray, np.ndarray], iam: Callable[[np.ndarray], np.ndarray] | None) -> np.ndarray:
    """Hour-mean beam factor cos+(theta) [x iam(theta) for glazing] of `_incidence`'s, shape (n_hours,)."""
    factor, aoi = incidence
    return (factor if iam is None else factor * iam(aoi)).mean(axis=1)


def _lit_share(factor: np.ndarray, sunlit: np.ndarray) -> np.ndarray:
    """EnergyPlus's hourly sunlit fraction of a face (hourly means of its timesteps') over the part of each hour
    its sun is up and in front of it by `_incidence`'s factor: the hour's mean counts the rest as unlit, which the
    sub-hour beam factor leaves out already (1 where the sun never faces it)."""
    share = (factor > 0.0).mean(axis=1)
    lit = np.asarray(sunlit, dtype=float)[:len(share)]
    return np.where(share > 0.0, np.minimum(lit / np.where(share > 0.0, share, 1.0), 1.0), 1.0)


# An hour whose sun is this far in front of a face (cos of incidence) and this high (degrees) at every sub-hour
# point: clear of sunrise and sunset, where the two suns' timing differs.
CLEAR_COS, CLEAR_ALTITUDE = 0.1, 10.0
SHADED_BELOW = 0.99  # EnergyPlus's sunlit fraction in such an hour below which something shades the face


def shaded_faces(latitude: float, longitude: float, time_zone: float,
                 faces: dict[str, tuple[float, float, np.ndarray]]) -> set[str]:
    """The faces (name -> azimuth, tilt, EnergyPlus's hourly sunlit fraction) that something shades: sunlit below
    SHADED_BELOW in an hour whose sun faces them by CLEAR_COS or more and stands CLEAR_ALTITUDE or higher
    throughout (a face that nothing shades is then lit whole: EnergyPlus's fraction is 1)."""
    if not faces:
        return set()
    n_hours = min(len(f) for _, _, f in faces.values())
    zenith, sun_az = _sun(latitude, longitude, time_zone, n_hours)
    high = zenith.max(axis=1) <= 90.0 - CLEAR_ALTITUDE
    clear: dict[tuple[float, float], np.ndarray] = {}
    shaded = set()
    for name, (azimuth, tilt, sunlit) in faces.items():
        if (azimuth, tilt) not in clear:
            clear[azimuth, tilt] = high & (_incidence(zenith, sun_az, azimuth, tilt)[0].min(axis=1) >= CLEAR_COS)
        hours = clear[azimuth, tilt]
        if hours.any() and float(np.min(np.asarray(sunlit, dtype=float)[:n_hours][hours])) < SHADED_BELOW:
            shaded.add(name)
    return shaded


@dataclass(frozen=True)
class SkyLight:
    """The hours' diffuse and direct light (W/m2) and the sun's per sub-hour point, for Perez's sky."""

    dhi: np.ndarray  # (n_hours,)
    dni: np.ndarray  # (n_hours,)
    zenith: np.ndarray  # (n_hours, SUBSTEPS), degrees
    azimuth: np.ndarray  # (n_hours, SUBSTEPS), degrees
    extraterrestrial: np.ndarray  # (n_hours, SUBSTEPS), W/m2 normal to the sun
    airmass: np.ndarray  # (n_hours, SUBSTEPS), relative


def _sky_light(zenith: np.ndarray, sun_azimuth: np.ndarray, dni: np.ndarray, dhi: np.ndarray) -> SkyLight:
    """The hours' light and sun positions for `_sky` (the year's calendar as `_sun`'s)."""
    import pvlib

    n_hours = zenith.shape[0]
    days = 1 + np.arange(n_hours) // 24
    extra = np.broadcast_to(np.asarray(pvlib.irradiance.get_extra_radiation(days), dtype=float)[:, None],
                            zenith.shape)
    airmass = np.asarray(pvlib.atmosphere.get_relative_airmass(zenith), dtype=float)
    return SkyLight(np.asarray(dhi, dtype=float)[:n_hours], np.asarray(dni, dtype=float)[:n_hours], zenith,
                    sun_azimuth, extra, airmass)


def _sky(light: SkyLight, azimuth: float, tilt: float, shading: SkyShading | None = None,
         sunlit: np.ndarray | None = None) -> np.ndarray:
    """Hour-mean sky diffuse per W/m2 of DHI on one orientation under Perez's sky, shape (n_hours,).

    shading and sunlit (hourly): a shading group's, which scale Perez's parts apart as EnergyPlus does: the
    isotropic sky by shading.isotropic, the horizon band by shading.horizon, the circumsolar light by sunlit.
    """
    import pvlib

    n, k = light.zenith.shape
    with np.errstate(invalid="ignore", divide="ignore"):  # the sun below the horizon: no anisotropic part
        parts = pvlib.irradiance.perez(tilt, azimuth, np.repeat(light.dhi, k), np.repeat(light.dni, k),
                                       light.extraterrestrial.ravel(), light.zenith.ravel(), light.azimuth.ravel(),
                                       light.airmass.ravel(), model="allsitescomposite1990", return_components=True)

    def hourly(name: str) -> np.ndarray:
        return np.nan_to_num(np.asarray(parts[name], dtype=float)).reshape(n, k).mean(axis=1)

    isotropic = float(pvlib.irradiance.isotropic(tilt, 1.0))
    if shading is None:
        poa = hourly("poa_sky_diffuse")
    else:
        # Perez's horizon part may be negative (a darkened horizon): the shaded sum, as its unshaded one, is >= 0.
        poa = np.maximum(hourly("poa_isotropic") * shading.isotropic + hourly("poa_horizon") * shading.horizon
                         + hourly("poa_circumsolar") * np.asarray(sunlit, dtype=float)[:n], 0.0)
        isotropic *= shading.isotropic
    lit = light.dhi > 0.0
    return np.where(lit, poa / np.where(lit, light.dhi, 1.0), isotropic)


def _hemispherical(tilt: float, ground_reflectance: float, iam: Callable[[np.ndarray], np.ndarray] | None
                   ) -> tuple[float, float]:
    """(sky IAM, ground factor) of one orientation: the sky's hemispherical mean IAM (1 for opaque faces) and the
    ground's isotropic view factor times the reflectance [x its hemispherical IAM for glazing]."""
    import pvlib

    ground = float(pvlib.irradiance.get_ground_diffuse(tilt, 1.0, albedo=ground_reflectance))
    if iam is None:
        return 1.0, ground
    ground *= float(pvlib.iam.marion_integrate(iam, tilt, "ground")) if tilt > 0 else 1.0
    return float(pvlib.iam.marion_integrate(iam, tilt, "sky")), ground


def solar_geometry(latitude: float, longitude: float, time_zone: float,
                   opaque_keys: list[tuple], window_keys: list[tuple], dni: np.ndarray,
                   dhi: np.ndarray, ground_reflectance: float = 0.2, n_hours: int = 8760,
                   sunlit: dict[str, np.ndarray] | None = None,
                   sky_shading: dict[str, SkyShading] | None = None) -> SolarGeometry:
    """The hourly geometry of the given orientation groups at a site (degrees north/east, time zone in h).

    dni, dhi: the weather file's hourly direct normal and diffuse horizontal light (W/m2, row k the hour [k, k+1)),
    which shape Perez's sky. sunlit: per shading group (a window key's fourth item, an opaque key's third) its
    hourly sunlit fraction, EnergyPlus's shadows of the building itself and of its shading surfaces, scaling the
    beam factor and the sky's circumsolar part over the part of each hour the sun faces the group (`_lit_share`);
    sky_shading: per shading group, the shares of its isotropic sky and horizon band the shading leaves it (`_sky`).
    """
    if min(len(dni), len(dhi)) < n_hours:
        raise ValueError(f"the sky needs {n_hours} hours of DNI and DHI, got {len(dni)} and {len(dhi)}")
    zenith, sun_az = _sun(latitude, longitude, time_zone, n_hours)
    light = _sky_light(zenith, sun_az, dni, dhi)
    window_keys = [window_key(k) for k in window_keys]  # unshaded, layers unknown: no fourth item on
    # Groups of one orientation (a window's transmitted and absorbed light, a wall and its windows) share the sun's
    # incidence, and of one shading too their sky: each computed once.
    incidences: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = {}
    skies: dict[tuple[float, float, str], np.ndarray] = {}

    def table(keys: list[tuple], iam_of, shade_of) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        beam = np.zeros((n_hours, len(keys)))
        sky = np.zeros((n_hours, len(keys)))
        ground = np.zeros(len(keys))
        for g, key in enumerate(keys):
            azimuth, tilt, iam, shade = float(key[0]), float(key[1]), iam_of(key), shade_of(key)
            if (azimuth, tilt) not in incidences:
                incidences[azimuth, tilt] = _incidence(zenith, sun_az, azimuth, tilt)
            lit = _lit_share(incidences[azimuth, tilt][0], sunlit[shade]) if shade else None
            beam[:, g] = _beam(incidences[azimuth, tilt], iam) * (1.0 if lit is None else lit)
            sky_iam, ground[g] = _hemispherical(tilt, ground_reflectance, iam)
            if (azimuth, tilt, shade) not in skies:
                shading = (sky_shading or {}).get(shade) if shade else None
                skies[azimuth, tilt, shade] = _sky(light, azimuth, tilt, shading, lit)
            sky[:, g] = skies[azimuth, tilt, shade] * sky_iam
        return beam, sky, ground

    opaque_keys = [opaque_key(k) for k in opaque_keys]
    ob, osky, ognd = table(opaque_keys, lambda key: None, lambda key: key[2])
    wb, wsky, wgnd = table(window_keys, lambda key: window_iam(key[2], key[4], key[5], key[6]), lambda key: key[3])
    return SolarGeometry(
        opaque_keys=tuple(opaque_keys), opaque_beam=ob, opaque_sky=osky,
        opaque_ground=ognd, window_keys=tuple(window_keys),
        window_beam=wb, window_sky=wsky, window_ground=wgnd)
