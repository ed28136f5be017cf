"""Synthetic buildings for the envelope physics tests: every element kind, windows, schedules, solar geometry."""

from __future__ import annotations

import numpy as np

from bear_fmu.model import BuildingSpec, Zone
from bear_fmu.model.envelope import (
    ENVELOPE_KEY, SCHEDULES_KEY, SOLAR_KEY, Element, EnvelopeData, Window, opaque_groups, window_groups,
)
from bear_fmu.model.gains import Schedules, SolarGeometry, Ventilation

HOURS = 8760
CONCRETE = (0.0769, 302400.0)  # 150 mm: R m2K/W, C J/m2K
INSULATION = (3.0, 0.0)
GYPSUM = (0.0794, 11100.0)
WOOD = (1.25, 98010.0)


def zone(name: str, x0: float, z0: float, height: float = 3.0) -> Zone:
    """A 10 x 10 m zone box starting at x0, z0."""
    return Zone(name=name, z_centroid=z0 + height / 2, xmin=x0, xmax=x0 + 10, ymin=0, ymax=10, zmin=z0,
                zmax=z0 + height, floor_area=100.0, exterior_net_wall_area=30.0, exterior_window_area=6.0,
                volume=300.0)


def two_zone_envelope() -> EnvelopeData:
    """Zone A on the ground (south wall and window, slab), zone B above it (roof, skylight, internal mass); the
    south wall, window and roof with TARP's forced convection, B's east wall and skylight with fixed films."""
    return EnvelopeData(
        zones=("A", "B"), volumes=(300.0, 300.0),
        elements=(
            Element("A_wall", "exterior", "A", 30.0, (GYPSUM, INSULATION, CONCRETE), azimuth=180.0, tilt=90.0,
                    sunlit=True, solar_absorptance=0.7, sky_view=0.5, outside_resistance=0.06, forced_film=3.2),
            Element("A_floor", "ground", "A", 100.0, ((4.3, 0.0), CONCRETE), position="floor", tilt=180.0),
            Element("A_ceiling", "interzone", "A", 100.0, (CONCRETE, GYPSUM), position="ceiling",
                    other_zone="B", tilt=0.0),
            Element("A_mass", "adiabatic", "A", 80.0, (WOOD,)),
            Element("B_roof", "exterior", "B", 100.0, ((5.0, 0.0), GYPSUM), position="ceiling", tilt=0.0,
                    sunlit=True, solar_absorptance=0.8, sky_view=1.0, forced_film=2.0),
            Element("B_wall", "exterior", "B", 30.0, (GYPSUM, INSULATION, GYPSUM), azimuth=90.0, tilt=90.0,
                    sunlit=True, solar_absorptance=0.6, sky_view=0.5),
            Element("B_mass", "adiabatic", "B", 60.0, (GYPSUM, GYPSUM)),
        ),
        windows=(
            Window("A_window", "A", 6.0, 2.0, 0.4, 0.3, azimuth=180.0, tilt=90.0, outside_resistance=0.06,
                   forced_film=2.2),
            Window("B_skylight", "B", 4.0, 2.8, 0.4, 0.32, azimuth=0.0, tilt=0.0),
        ),
        people_radiant_fraction=(0.3, 0.3),
    )


def synthetic_schedules(rng: np.random.Generator, zones: tuple[str, ...] = ("A", "B")) -> Schedules:
    """A year of varied hourly gains, occupants, infiltration (with door-like bursts) and a ventilation fan."""
    hour = np.arange(HOURS)
    day = ((hour % 24 >= 8) & (hour % 24 < 18)).astype(float)
    m = len(zones)

    def pos(scale: float) -> np.ndarray:
        return scale * (0.2 + day[:, None]) * rng.uniform(0.5, 1.5, (HOURS, m))

    infiltration = pos(20.0)
    infiltration[::97, 0] += 2000.0  # a door left open now and then
    return Schedules(
        zones=zones, convective=pos(400.0), radiant=pos(300.0), shortwave=pos(100.0),
        occupants=np.round(pos(5.0)), activity=np.full((HOURS, m), 120.0), infiltration=infiltration,
        sky_deficit=rng.uniform(20.0, 90.0, HOURS),
        ventilation=(Ventilation(zones[-1], np.full(HOURS, 3000.0), min_indoor=24.0),),
        wind_speed=rng.uniform(0.0, 8.0, HOURS), wind_direction=rng.uniform(0.0, 360.0, HOURS),
    )


def synthetic_solar(data: EnvelopeData) -> SolarGeometry:
    """A daily sun: beam factors following a half sine from 6:00 to 18:00, constant sky and ground factors."""
    hour = np.arange(HOURS) % 24
    sun = np.clip(np.sin(np.pi * (hour - 6) / 12.0), 0.0, None)
    og, wg = opaque_groups(data.elements), window_groups(data.windows)
    return SolarGeometry(
        opaque_keys=tuple(og), opaque_beam=np.column_stack([sun * (0.4 + 0.1 * k) for k in range(len(og))]),
        opaque_sky=np.full((HOURS, len(og)), 0.5), opaque_ground=np.full(len(og), 0.1),
        window_keys=tuple(wg), window_beam=np.column_stack([sun * 0.35 for _ in wg]),
        window_sky=np.full((HOURS, len(wg)), 0.45), window_ground=np.full(len(wg), 0.08))


def two_zone_spec(with_schedules: bool = True, seed: int = 7) -> BuildingSpec:
    """The two-zone building as a spec with its envelope (and schedules and solar geometry)."""
    data = two_zone_envelope()
    extra = {ENVELOPE_KEY: data.to_dict()}
    if with_schedules:
        extra[SCHEDULES_KEY] = synthetic_schedules(np.random.default_rng(seed)).to_dict()
        extra[SOLAR_KEY] = synthetic_solar(data).to_dict()
    return BuildingSpec("two-zone", (zone("A", 0.0, 0.0), zone("B", 0.0, 3.0)), extra=extra)


def weather(rng: np.random.Generator, n: int = HOURS) -> np.ndarray:
    """Per step (t, T_out, T_ground, ghi, dni, dhi): daily and yearly cycles with noise."""
    t = np.arange(n) * 3600.0
    hour = (t / 3600.0) % 24
    sun = np.clip(np.sin(np.pi * (hour - 6) / 12.0), 0.0, None)
    t_out = 10 + 12 * np.sin(2 * np.pi * t / (365 * 86400.0)) + 6 * np.sin(np.pi * (hour - 9) / 12.0)
    t_out += rng.normal(0.0, 1.0, n)
    dni = 700 * sun * rng.uniform(0.3, 1.0, n)
    dhi = 120 * sun
    ghi = dhi + 0.6 * dni
    return np.column_stack([t, t_out, np.full(n, 12.0), ghi, dni, dhi])
