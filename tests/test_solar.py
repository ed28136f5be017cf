"""Solar geometry: the sun's position against spherical trigonometry, plane-of-array irradiance against pvlib,
the sky's diffuse light on walls against EnergyPlus's."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pvlib = pytest.importorskip("pvlib")

from bear_fmu.solar import SUBSTEPS, solar_geometry  # noqa: E402

DENVER = (39.74, -104.99, -7.0)
HOURS = 24 * 365
DARK = (np.zeros(HOURS), np.zeros(HOURS))  # (DNI, DHI): no light, the sky's isotropic view factors
JUNE_21_NOON = (171 * 24 + 12)  # hour [12:00, 13:00) local standard time of 21 June (day 172)
SOUTH_WALL, ROOF, EAST_WALL = (180.0, 90.0), (0.0, 0.0), (90.0, 90.0)


def _sun_by_hand(day_of_year: int, hour: float, lat: float, lon: float, tz: float) -> tuple[float, float]:
    """(cos zenith, cos of incidence on a south wall) from Cooper's declination and the equation of time."""
    decl = np.radians(23.45) * np.sin(2 * np.pi * (284 + day_of_year) / 365)
    b = 2 * np.pi * (day_of_year - 81) / 364
    eot_min = 9.87 * np.sin(2 * b) - 7.53 * np.cos(b) - 1.5 * np.sin(b)
    solar_time = hour + (4 * (lon - 15 * tz) + eot_min) / 60.0
    omega = np.radians(15 * (solar_time - 12))
    phi = np.radians(lat)
    cos_z = np.sin(phi) * np.sin(decl) + np.cos(phi) * np.cos(decl) * np.cos(omega)
    cos_south = -np.cos(phi) * np.sin(decl) + np.sin(phi) * np.cos(decl) * np.cos(omega)
    return cos_z, cos_south


def test_hour_mean_beam_factors_follow_the_sun():
    geo = solar_geometry(*DENVER, [ROOF, SOUTH_WALL], [], *DARK, n_hours=HOURS)
    times = JUNE_21_NOON % 24 + (np.arange(SUBSTEPS) + 0.5) / SUBSTEPS
    cos_z, cos_south = _sun_by_hand(172, times, *DENVER)
    roof, wall = geo.opaque_beam[JUNE_21_NOON]
    assert roof == pytest.approx(cos_z.mean(), rel=5e-3)
    assert wall == pytest.approx(np.clip(cos_south, 0, None).mean(), rel=2e-2)
    assert geo.opaque_beam[JUNE_21_NOON - 12, :].max() == 0.0  # midnight: no sun
    assert geo.opaque_sky[JUNE_21_NOON].tolist() == pytest.approx([1.0, 0.5])  # unlit: isotropic
    assert geo.opaque_ground.tolist() == pytest.approx([0.0, 0.1])


def test_plane_of_array_irradiance_matches_pvlib():
    """DNI beam + DHI sky + GHI ground equals pvlib's Perez POA averaged over the same sub-hour times."""
    hour = 171 * 24 + 8  # 08:00-09:00 on 21 June: the east wall in full sun
    dni, dhi, ghi = 750.0, 110.0, 600.0
    light = np.zeros(HOURS), np.zeros(HOURS)
    light[0][hour], light[1][hour] = dni, dhi
    geo = solar_geometry(*DENVER, [EAST_WALL], [], *light, ground_reflectance=0.25, n_hours=HOURS)
    local = pd.Timestamp("2001-06-21 08:00") + pd.to_timedelta((np.arange(SUBSTEPS) + 0.5) / SUBSTEPS, unit="h")
    sun = pvlib.solarposition.get_solarposition((local + pd.Timedelta(hours=7)).tz_localize("UTC"), *DENVER[:2])
    poa = pvlib.irradiance.get_total_irradiance(
        90.0, 90.0, sun["apparent_zenith"], sun["azimuth"], dni, ghi, dhi, albedo=0.25, model="perez",
        dni_extra=pvlib.irradiance.get_extra_radiation(172), airmass=pvlib.atmosphere.get_relative_airmass(
            sun["apparent_zenith"]), model_perez="allsitescomposite1990")["poa_global"].mean()
    ours = dni * geo.opaque_beam[hour, 0] + dhi * geo.opaque_sky[hour, 0] + ghi * geo.opaque_ground[0]
    assert ours == pytest.approx(poa, rel=1e-9)
    # A sunlit east wall in the morning sees more of the sky's light than an isotropic sky gives it.
    assert geo.opaque_sky[hour, 0] > 0.5 * 1.2


def test_sky_diffuse_on_walls_matches_energyplus(shared_dir: Path, tmp_path: Path) -> None:
    """A year of sky diffuse on the four walls of ASHRAE 140's box in Fairbanks: EnergyPlus's (its anisotropic
    sky) against ours from the same weather file; an isotropic sky would miss the south wall's by a third."""
    from bear_fmu.energyplus.runner import run_energyplus
    from bear_fmu.weather import read_epw

    model = json.loads((Path(__file__).resolve().parents[1] / "validation" / "ashrae140" / "models"
                        / "600FF.epJSON").read_text())
    name = "Surface Outside Face Incident Sky Diffuse Solar Radiation Rate per Area"
    model["Output:Variable"] = {"sky": {"key_value": "*", "variable_name": name, "reporting_frequency": "Hourly"}}
    model["Output:SQLite"] = {"sql": {"option_type": "Simple"}}
    (tmp_path / "box.epJSON").write_text(json.dumps(model))
    epw = shared_dir / "weather" / "USA_AK_Fairbanks.Intl.AP.702610_TMY3.epw"
    out = run_energyplus(tmp_path / "box.epJSON", epw, tmp_path / "run", progress=False)
    with sqlite3.connect(out / "eplusout.sql") as db:
        totals = dict(db.execute(
            "select d.KeyValue, sum(r.Value) from ReportData r join ReportDataDictionary d on "
            "r.ReportDataDictionaryIndex = d.ReportDataDictionaryIndex where d.Name = ? group by d.KeyValue",
            (name,)).fetchall())
    weather = read_epw(epw)
    walls = {"ZONE SOUTH WALL": 180.0, "ZONE EAST WALL": 90.0, "ZONE NORTH WALL": 0.0, "ZONE WEST WALL": 270.0}
    geo = solar_geometry(weather.latitude, weather.longitude, weather.time_zone,
                         [(azimuth, 90.0) for azimuth in walls.values()], [], weather.data["dni"].to_numpy(),
                         weather.data["dhi"].to_numpy())
    ours = weather.data["dhi"].to_numpy() @ geo.opaque_sky
    theirs = np.array([totals[wall] for wall in walls])
    assert ours == pytest.approx(theirs, rel=0.04)
    assert 0.5 * weather.data["dhi"].sum() < 0.7 * theirs[0]  # isotropic: a third short on the south wall


@pytest.mark.parametrize("case", ["610", "630"])
def test_shaded_windows_see_the_sky_energyplus_leaves_them(shared_dir: Path, tmp_path: Path, case: str) -> None:
    """ASHRAE 140's windows under an overhang (610: south; 630: east and west, with fins too) in Denver: the share of the isotropic sky
    the shading leaves each window, from the eio's vertices, against EnergyPlus's own (its eio's long-wave sky view
    factor, the geometric one times that share, to two decimals); and a year of sky diffuse on them against
    EnergyPlus's, its circumsolar part shaded by EnergyPlus's sunlit fraction as the beam is: within 7 % (measured:
    610's south windows -0.5 %, 630's east -5.9 % and west -3.3 %; unshaded, 620's east, west and south walls get
    2.3 to 3.2 % less of this weather's sky than in EnergyPlus), where the unshaded sky gives them 25 % (610) and
    50 % (630) more."""
    from bear_fmu.energyplus.envelope import _fields, _header, shading_geometry
    from bear_fmu.energyplus.envelope_run import SUNLIT
    from bear_fmu.model.shading import sky_shading
    from bear_fmu.energyplus.runner import run_energyplus
    from bear_fmu.weather import read_epw

    model = json.loads((Path(__file__).resolve().parents[1] / "validation" / "ashrae140" / "models"
                        / f"{case}.epJSON").read_text())
    name = "Surface Outside Face Incident Sky Diffuse Solar Radiation Rate per Area"
    model["Output:Variable"] = {v: {"key_value": "*", "variable_name": v, "reporting_frequency": "Hourly"}
                                for v in (name, SUNLIT)}
    model["Output:SQLite"] = {"sql": {"option_type": "Simple"}}
    model["Output:Surfaces:List"] = {"list": {"report_type": "DetailsWithVertices"}}
    (tmp_path / "box.epJSON").write_text(json.dumps(model))
    epw = shared_dir / "weather" / "725650TYCST.epw"
    out = run_energyplus(tmp_path / "box.epJSON", epw, tmp_path / "run", progress=False)
    eio = (out / "eplusout.eio").read_text()
    polygons, shades = shading_geometry(eio)
    lines = eio.splitlines()
    names = _header(lines, "HeatTransfer Surface")
    records = {f[1]: dict(zip(names, f[1:])) for f in map(_fields, lines) if f[0] == "HeatTransfer Surface"}
    windows = sorted(w for w in polygons if records[w]["Surface Class"] == "Window")
    assert len(windows) == 2 and len(polygons) > 2 and shades  # the box's sun-exposed walls and roof too
    skies = {w: sky_shading(polygons[w], shades) for w in windows}
    for w in windows:
        theirs = float(records[w]["ViewFactorToSky-IR"]) / float(records[w]["ViewFactorToSky"])
        assert skies[w].isotropic == pytest.approx(theirs, abs=0.02)
    with sqlite3.connect(out / "eplusout.sql") as db:
        def hourly(variable: str, key: str) -> np.ndarray:
            return np.array([v for (v,) in db.execute(
                "select r.Value from ReportData r join ReportDataDictionary d on r.ReportDataDictionaryIndex = "
                "d.ReportDataDictionaryIndex where d.Name = ? and d.KeyValue = ? order by r.TimeIndex",
                (variable, key))])
        theirs = np.array([hourly(name, w).sum() for w in windows])
        sunlit = {w: hourly(SUNLIT, w) for w in windows}
    weather = read_epw(epw)
    # panes 0: the sky before the glass; the last, the first window unshaded
    keys = [(float(records[w]["Azimuth {deg}"]), 90.0, 0, w) for w in windows] + \
        [(float(records[windows[0]]["Azimuth {deg}"]), 90.0, 0)]
    geo = solar_geometry(weather.latitude, weather.longitude, weather.time_zone, [], keys,
                         weather.data["dni"].to_numpy(), weather.data["dhi"].to_numpy(), sunlit=sunlit,
                         sky_shading=skies)
    ours = weather.data["dhi"].to_numpy() @ geo.window_sky
    assert ours[:2] == pytest.approx(theirs, rel=0.07)
    assert ours[2] > 1.2 * theirs[0]


def test_glazing_transmits_less_at_grazing_incidence():
    geo = solar_geometry(*DENVER, [SOUTH_WALL], [(180.0, 90.0, 1), (180.0, 90.0, 2)], *DARK, n_hours=HOURS)
    december_noon = 354 * 24 + 12
    ratio = geo.window_beam / geo.opaque_beam[:, [0]].clip(1e-12)
    # South wall at noon: incidence ~74 degrees in June, ~27 in December; two panes lose more than one.
    assert ratio[JUNE_21_NOON, 1] < ratio[JUNE_21_NOON, 0] < ratio[december_noon, 0] <= 1.0
    assert ratio[december_noon, 1] > 0.95
    assert ratio[JUNE_21_NOON, 1] < 0.7
    assert 0.0 < geo.window_sky[0, 1] < geo.window_sky[0, 0] < geo.opaque_sky[0, 0]


def test_a_face_is_shaded_where_energyplus_shades_it_in_a_clear_hour_and_lit_over_the_sun_s_share():
    """The sunlit fraction of an hour counts the part the sun faces the face (the sub-hour beam leaves the rest
    out already); a face is shaded where the fraction falls in an hour the sun faces it high and square."""
    from bear_fmu.solar import _incidence, _lit_share, _sun, shaded_faces

    zenith, sun_az = _sun(*DENVER, HOURS)
    factor = _incidence(zenith, sun_az, *SOUTH_WALL)[0]
    facing = (factor > 0.0).mean(axis=1)  # EnergyPlus's hourly mean of a face nothing shades
    assert _lit_share(factor, facing) == pytest.approx(1.0)
    sunrise = np.flatnonzero((facing > 0.0) & (facing < 1.0))[0]
    half = np.where(np.arange(HOURS) == sunrise, 0.5 * facing, facing)  # half of what it saw of the sun, shaded
    assert _lit_share(factor, half)[sunrise] == pytest.approx(0.5)
    noon_shadow = np.where(np.arange(HOURS) == JUNE_21_NOON + 24 * 170, 0.6, facing)  # a December noon
    assert shaded_faces(*DENVER, {"lit": (*SOUTH_WALL, facing), "half at sunrise": (*SOUTH_WALL, half),
                                  "noon shadow": (*SOUTH_WALL, noon_shadow)}) == {"noon shadow"}


def test_the_building_shades_its_own_walls_and_windows_as_in_energyplus(shared_dir: Path, tmp_path: Path,
                                                                         module_cache) -> None:
    """OfficeSmall (its attic's eaves shade the walls and windows below) in Tucson: a year of beam light on each
    facade's walls and through its windows, ours against EnergyPlus's, within 5 % (measured: walls south -0.1 %,
    east -2.2 %, north -4.1 %, west +0.9 %; windows +0.5, -1.1, -4.5, +0.3 %; the north facade sees least of the
    sun), where the same faces unshaded get 8 to 60 % more than EnergyPlus's (walls 28 to 60 %, windows 8 to 21 %)."""
    from bear_fmu.energyplus.envelope import load_envelope_building
    from bear_fmu.energyplus.envelope_run import run_model
    from bear_fmu.energyplus.ground import resolve_ground
    from bear_fmu.energyplus.prototypes import prototype_path
    from bear_fmu.energyplus.protocols import read_output
    from bear_fmu.energyplus.runner import load_model, run_energyplus, save_epjson
    from bear_fmu.model.envelope import EnvelopeData, window_group
    from bear_fmu.model.gains import SolarGeometry
    from bear_fmu.weather import read_epw, resolve_weather

    names = {"wall": "Surface Outside Face Incident Beam Solar Radiation Rate per Area",
             "window": "Surface Window Transmitted Beam Solar Radiation Rate"}
    epw = resolve_weather("Hot_Dry").path
    # the free-floating year the envelope data come from, with EnergyPlus's light on each face reported
    model = run_model(load_model(prototype_path("OfficeSmall"), tmp_path / "convert"), "free-float",
                      resolve_ground("OfficeSmall", read_epw(epw))[0], "01-01:12-31", [])
    model["Output:Variable"] = {v: {"key_value": "*", "variable_name": v, "reporting_frequency": "Hourly"}
                                for v in names.values()}
    table = read_output(run_energyplus(save_epjson(model, tmp_path / "run" / "in.epJSON"), epw, tmp_path / "run",
                                       progress=False) / "eplusout.csv")

    def year(variable: str, key: str) -> float:  # Wh (per m2 for a wall): the hours' sum
        return float(np.nansum(table[(variable, key)].to_numpy(dtype=float)))

    spec = load_envelope_building("OfficeSmall", "Hot_Dry", progress=False)
    envelope = EnvelopeData.from_dict(spec.extra["envelope"])
    solar = SolarGeometry.from_dict(spec.extra["solar"])
    weather = read_epw(epw).data
    dni = weather["dni"].to_numpy()[:HOURS]
    bare_key = {window_group(w): window_group(w)[:3] + ("",) + window_group(w)[4:] for w in envelope.windows}
    unshaded = solar_geometry(*(spec.extra["site"][k] for k in ("latitude", "longitude", "time_zone")),
                              [(az, tilt) for az, tilt, _ in solar.opaque_keys], sorted(set(bare_key.values())),
                              dni, weather["dhi"].to_numpy()[:HOURS])
    # A zone's faces of one kind and orientation share a group (its sunlit fraction their area-weighted mean).
    walls = [e for e in envelope.elements if e.kind == "exterior" and e.position == "wall"]
    assert len(walls) > 4 and all(e.shading for e in walls) and all(w.shading for w in envelope.windows)
    for group in sorted({e.shading for e in walls}):
        faces = [e for e in walls if e.shading == group]
        g = list(solar.opaque_keys).index((round(faces[0].azimuth, 1), round(faces[0].tilt, 1), group))
        ours, bare = (sum(e.area for e in faces) * dni @ geo.opaque_beam[:, g] for geo in (solar, unshaded))
        theirs = sum(e.area * year(names["wall"], e.name) for e in faces)
        assert ours == pytest.approx(theirs, rel=0.05), group
        assert bare > 1.05 * theirs, group
    for group in sorted({w.shading for w in envelope.windows}):
        faces = [w for w in envelope.windows if w.shading == group]
        ours = sum(w.area * w.transmittance * dni @ solar.window_beam[:, list(solar.window_keys).index(
            window_group(w))] for w in faces)
        bare = sum(w.area * w.transmittance * dni @ unshaded.window_beam[:, list(unshaded.window_keys).index(
            bare_key[window_group(w)])] for w in faces)
        theirs = sum(year(names["window"], w.name) for w in faces)
        assert ours == pytest.approx(theirs, rel=0.05), group
        assert bare > 1.05 * theirs, group
