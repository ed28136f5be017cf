"""A user's own EnergyPlus model through every command: no people, no HVAC, its own ground, its infiltration kinds.

The model is ASHRAE Standard 140's case 600FF (validation/ashrae140/models: one zone, an OtherEquipment gain, no
People, no HVAC, a ground temperature object at 10 degC, DesignFlowRate infiltration) in the standard's weather.
"""

from __future__ import annotations

import copy
import json
import re
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from bear_fmu.energyplus.envelope import EnvelopeExtractionError, check_airflow, parse_constructions
from bear_fmu.energyplus.ground import model_ground, parse_ground, resolve_ground

ROOT = Path(__file__).resolve().parents[1]
ASHRAE = ROOT / "validation" / "ashrae140"
sys.path.insert(0, str(ASHRAE))

import models  # noqa: E402  (the ASHRAE 140 case models)

FREE_FLOAT = ASHRAE / "models" / "600FF.epJSON"


@pytest.fixture(scope="module")
def denver(shared_dir: Path) -> Path:
    """The ASHRAE 140 weather file (Denver), used from ../shared."""
    path = shared_dir / "weather" / "725650TYCST.epw"
    if not path.is_file():
        pytest.skip("725650TYCST.epw is not in ../shared/weather")
    return path


def test_committed_models_are_the_generator_s(tmp_path: Path) -> None:
    """Every committed case model is what models.py writes (the models are made from the specification)."""
    for path in models.write_models(tmp_path):
        assert json.loads(path.read_text()) == json.loads((ASHRAE / "models" / path.name).read_text()), path.name


def test_every_case_has_the_standard_s_ranges() -> None:
    """A free-floating case has ranges for its three temperatures; a conditioned one for each annual load it has
    a system for (650's and 950's heating, below -100 degC, none); every range ordered low < high."""
    import run  # validation/ashrae140/run.py

    for case in models.CASES:
        band = models.setpoints(case)
        expected = set(run.FREE_FLOAT) if band is None else (
            {"cooling_MWh"} | ({"heating_MWh"} if max(band[0]) > -100.0 else set()))
        assert set(run.RANGES[case]) == expected, case
        assert all(low < high for low, high in run.RANGES[case].values()), case


def test_model_ground_is_used_unless_overridden(tmp_path: Path, denver: Path) -> None:
    """The model's own Site:GroundTemperature:BuildingSurface (10 degC), 'weather' or 12 values override it."""
    assert resolve_ground(str(FREE_FLOAT), denver) == (
        [10.0] * 12, "the model's Site:GroundTemperature:BuildingSurface")
    weather, source = resolve_ground(str(FREE_FLOAT), denver, "weather")
    assert weather != [10.0] * 12 and source == "BEAR's table (Denver)"
    assert resolve_ground(str(FREE_FLOAT), denver, parse_ground(",".join(["5"] * 12))) == ([5.0] * 12, "given")
    # BEAR's prototypes keep BEAR's table (their own objects are Denver's, whatever the weather).
    from bear_fmu.energyplus.prototypes import prototype_path

    assert resolve_ground("OfficeSmall", "Chicago") == resolve_ground(str(prototype_path("OfficeSmall")), "Chicago",
                                                                      "weather")
    assert resolve_ground(str(prototype_path("OfficeSmall")), "Chicago")[1] == (
        "the model's Site:GroundTemperature:FCfactorMethod")
    idf = tmp_path / "g.idf"
    idf.write_text("Site:GroundTemperature:FCfactorMethod,\n  1,2,3,4,5,6,  ! comment\n  7,8,9,10,11,12;\n")
    assert model_ground(idf) == ([float(v) for v in range(1, 13)], "Site:GroundTemperature:FCfactorMethod")
    with pytest.raises(ValueError, match="12 comma-separated"):
        parse_ground("1,2,3")


def test_infiltration_kinds() -> None:
    """Constant and wind-driven design flows are taken; state-dependent flows are refused, naming the object."""
    model = models.case_model("600FF")
    check_airflow(model)  # 0.5 air changes per hour, constant
    wind = copy.deepcopy(model)
    wind["ZoneInfiltration:DesignFlowRate"]["ZONE INFILTRATION"]["velocity_term_coefficient"] = 0.224
    check_airflow(wind)
    temperature = copy.deepcopy(model)
    temperature["ZoneInfiltration:DesignFlowRate"]["ZONE INFILTRATION"]["temperature_term_coefficient"] = 0.03
    with pytest.raises(EnvelopeExtractionError, match="ZONE INFILTRATION: a temperature term"):
        check_airflow(temperature)
    for kind in ("ZoneInfiltration:EffectiveLeakageArea", "ZoneInfiltration:FlowCoefficient", "ZoneMixing"):
        other = copy.deepcopy(model)
        other[kind] = {"LEAK": {"zone_or_space_name": "ZONE"}}
        with pytest.raises(EnvelopeExtractionError, match=f"{kind} LEAK: not supported.*supported: "):
            check_airflow(other)


def test_eio_read_by_column_names() -> None:
    """Constructions are read by the header's names: the same values whatever the order of the columns."""
    header = ["! <Construction CTF>,Construction Name,Index,#Layers,#CTFs,Time Step {hours},"
              "ThermalConductance {w/m2-K},OuterThermalAbsorptance,InnerThermalAbsorptance,OuterSolarAbsorptance,"
              "InnerSolarAbsorptance,Roughness",
              "! <Material CTF Summary>,Material Name,Thickness {m},Conductivity {w/m-K},Density {kg/m3},"
              "Specific Heat {J/kg-K},ThermalResistance {m2-K/w}",
              "! <Material:Air CTF Summary>,Material Name,ThermalResistance {m2-K/w}"]
    records = [" Construction CTF,WALL,1,2,6,0.25,2.0,0.9,0.8,0.6,0.5,Rough",
               " Material CTF Summary,BLOCK,0.1,0.5,1400,1000,0.2",
               " Material:Air CTF Summary,GAP,0.18"]
    expected = {"WALL": {"layers": [(0.2, 1400 * 1000 * 0.1), (0.18, 0.0)], "absorptance": {
        "thermal_out": 0.9, "thermal_in": 0.8, "solar_out": 0.6, "solar_in": 0.5}}}
    assert parse_constructions(header + records) == expected
    # The same records with the material columns in another order (a later EnergyPlus, say).
    moved = [header[0], "! <Material CTF Summary>,Material Name,ThermalResistance {m2-K/w},Specific Heat {J/kg-K},"
             "Density {kg/m3},Conductivity {w/m-K},Thickness {m}", header[2],
             records[0], " Material CTF Summary,BLOCK,0.2,1000,1400,0.5,0.1", records[2]]
    assert parse_constructions(moved) == expected


def test_own_epjson_through_build_fmu_and_validate(tmp_path: Path, denver: Path) -> None:
    """`build-fmu` of the model (envelope, no U-values) and `validate` from the command line against EnergyPlus."""
    from bear_fmu.cli import main

    fmu = tmp_path / "600FF.fmu"
    assert main(["build-fmu", str(FREE_FLOAT), "--weather", str(denver), "-o", str(fmu)]) == 0
    with zipfile.ZipFile(fmu) as z:
        description = z.read("modelDescription.xml").decode()
    assert 'name="U_' not in description  # no U-values: the envelope physics does not use them
    assert re.search(r'name="physics"[^>]*description="Model physics: envelope"', description)
    out = tmp_path / "report"
    assert main(["validate", "--building", str(FREE_FLOAT), "--weather", str(denver), "--protocol", "free-float",
                 "--spinup-days", "25", "--no-figures", "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert "the model's Site:GroundTemperature:BuildingSurface: " + ", ".join(["10"] * 12) in report
    assert "| physics | envelope |" in report  # the one default physics
    rmse = float(re.search(r"\| all \| ([-\d.]+) \|", report).group(1))
    assert rmse < 1.5  # K, hourly, against EnergyPlus's year of the same model


def test_ashrae_600ff_end_to_end(denver: Path) -> None:
    """Case 600FF through EnergyPlus and the envelope FMU: every metric in the standard's range, near EnergyPlus."""
    import run  # validation/ashrae140/run.py

    rows = {r["metric"]: r for r in run.case_rows("600FF", ("envelope",), "c")}
    for metric, (low, high) in run.RANGES["600FF"].items():
        assert low <= rows[metric]["energyplus"] <= high, metric  # the model is the standard's
        assert low <= rows[metric]["envelope"] <= high, metric
    assert abs(rows["T_mean"]["envelope"] - rows["T_mean"]["energyplus"]) < 0.5
    assert abs(rows["T_min"]["envelope"] - rows["T_min"]["energyplus"]) < 1.0
    assert np.isfinite(rows["T_max"]["envelope"])


def test_own_epjson_in_the_environment(denver: Path) -> None:
    """BearEnv on the model: the envelope physics, the model's ground, the native and FMU backends alike."""
    from bear_fmu.env import BearEnv

    observations = []
    for backend in ("native", "fmu"):
        env = BearEnv(building=str(FREE_FLOAT), weather=str(denver), backend=backend)
        assert env.task.settings.physics == "envelope" and env.task.ground12 == (10.0,) * 12
        env.reset(seed=0)
        for _ in range(24):
            obs, *_ = env.step(np.zeros(env.action_space.shape))
        observations.append(obs)
        env.close()
    np.testing.assert_allclose(observations[0], observations[1], rtol=1e-9, atol=1e-9)


def test_a_model_without_windows(tmp_path: Path, denver: Path) -> None:
    """A building without a window (a test cell, a store room): its solar tables have its sunlit walls' and roof's
    groups and no window's, the model builds and its walls and roof take the sun (the tables of no window had no
    length, and the model failed to build)."""
    from bear_fmu.energyplus.envelope import load_envelope_building
    from bear_fmu.model import BuildingModel, ModelSettings
    from bear_fmu.model.gains import SolarGeometry

    model = models.case_model("900FF")
    del model["FenestrationSurface:Detailed"]
    path = tmp_path / "900FF-no-windows.epJSON"
    path.write_text(json.dumps(model))
    spec = load_envelope_building(str(path), str(denver), progress=False)
    solar = SolarGeometry.from_dict(spec.extra["solar"])
    assert solar.window_beam.shape == (8760, 0) and solar.opaque_beam.shape[0] == 8760 and solar.opaque_keys
    building = BuildingModel(spec, ModelSettings(physics="envelope"))
    step, x = building.stepper(3600.0), building.state_from_zones(20.0)
    noon = (171 * 24 + 12) * 3600.0  # 21 June, 12:00
    sunny = step.step(noon, x, 20.0, 10.0, 900.0, 800.0, 100.0)
    dark = step.step(noon, x, 20.0, 10.0, 0.0, 0.0, 0.0)
    assert np.all(sunny >= dark) and sunny[0] > dark[0]


def test_ashrae_models_give_the_standard_s_energyplus(denver: Path) -> None:
    """The models are the standard's: EnergyPlus on 600 and 900 gives the annual heating and cooling of the
    standard's own EnergyPlus results (run.STANDARD_ENERGYPLUS) to 2 %; through the envelope FMU both cases' loads
    are inside the acceptance criteria and within 10 % of EnergyPlus's."""
    import run  # validation/ashrae140/run.py

    for case in ("600", "900"):
        rows = {r["metric"]: r for r in run.case_rows(case, ("envelope",), "c")}
        for metric in ("heating_MWh", "cooling_MWh"):
            r = rows[metric]
            assert r["energyplus"] == pytest.approx(r["standard_energyplus"], rel=0.02), (case, metric)
            low, high = run.RANGES[case][metric]
            assert low <= r["envelope"] <= high, (case, metric)
            assert r["envelope"] == pytest.approx(r["energyplus"], rel=0.10), (case, metric)


def test_a_face_without_wind_has_still_air(tmp_path: Path, denver: Path) -> None:
    """The raised floor is NoWind: its exterior film is the one at zero wind, under the model's DOE-2 (films fixed:
    no forced part) and under TARP (its forced part zero); the walls, WindExposed, have a stronger film, under
    TARP with forced convection that follows the hour's wind."""
    from bear_fmu.energyplus.envelope import load_envelope_building
    from bear_fmu.model.envelope import EnvelopeData, outside_film
    from bear_fmu.model.exterior import ROUGHNESS, doe2_film

    tarp = models.case_model("600FF")
    tarp["SurfaceConvectionAlgorithm:Outside"] = {"SurfaceConvectionAlgorithm:Outside 1": {"algorithm": "TARP"}}
    (tmp_path / "600FF-TARP.epJSON").write_text(json.dumps(tarp))
    for model, algorithm in ((FREE_FLOAT, "DOE-2"), (tmp_path / "600FF-TARP.epJSON", "TARP")):
        spec = load_envelope_building(str(model), str(denver), progress=False)
        elements = EnvelopeData.from_dict(spec.extra["envelope"]).elements
        floor = next(e for e in elements if e.name == "ZONE FLOOR")
        assert floor.kind == "exterior" and floor.forced_film == (0.0 if algorithm == "TARP" else None)
        still = (doe2_film(ROUGHNESS["rough"], 0.0, floor.emissivity_out, -1.0) if algorithm == "DOE-2"
                 else outside_film(0.0, floor.emissivity_out))
        assert floor.outside_resistance == pytest.approx(still), algorithm
        walls = [e for e in elements if e.kind == "exterior" and e.position == "wall"]
        assert walls and all(w.outside_resistance < floor.outside_resistance for w in walls), algorithm
        assert all((w.forced_film is not None and w.forced_film > 0.0) == (algorithm == "TARP") for w in walls)


def test_overhang_shades_the_windows(denver: Path) -> None:
    """Case 610's overhang: EnergyPlus's sunlit fraction scales the beam of the windows and of the wall under it
    (one group each: the zone's shaded faces of a kind and orientation share one), the overhang's geometry their
    sky, also the windows' long-wave view of it (EnergyPlus's eio: 0.40 of the window's 0.50); annual heating and
    cooling within 10 %, and the overhang's own effect, 610's cooling as a share of 600's (no overhang), within
    5 % of EnergyPlus's."""
    import run  # validation/ashrae140/run.py

    from bear_fmu.energyplus.envelope import load_envelope_building

    spec = load_envelope_building(str(run.model_path("610")), str(denver), progress=False)
    keys = spec.extra["solar"]["window_keys"]
    # One shading group for the two south windows, for the light their panes pass and the light they absorb.
    assert [(k[3], k[5]) for k in keys] == [("window ZONE 180 90", part) for part in ("", "absorbed")]
    assert [k[2] for k in spec.extra["solar"]["opaque_keys"] if k[:2] == [180.0, 90.0]] == ["opaque ZONE 180 90"]
    assert [w["sky_view"] for w in spec.extra["envelope"]["windows"]] == pytest.approx([0.40, 0.40], abs=0.005)
    rows = {r["metric"]: r for r in run.case_rows("610", ("envelope",), "c")}
    for load in ("heating_MWh", "cooling_MWh"):
        assert abs(rows[load]["envelope"] / rows[load]["energyplus"] - 1) < 0.10, load
    bare = {r["metric"]: r for r in run.case_rows("600", ("envelope",), "c")}["cooling_MWh"]
    shaded = {source: rows["cooling_MWh"][source] / bare[source] for source in ("envelope", "energyplus")}
    assert shaded["energyplus"] < 0.8  # the overhang matters
    assert abs(shaded["envelope"] / shaded["energyplus"] - 1) < 0.05, shaded


def test_u_values_only_where_a_physics_needs_them(denver: Path, capsys: pytest.CaptureFixture) -> None:
    """paper without U-values says how to give them; with --u-values it runs; envelope needs none."""
    from bear_fmu.cli import main

    base = ["describe", str(FREE_FLOAT), "--weather", str(denver)]
    assert main(base + ["--physics", "paper"]) != 0
    assert "--u-values INTWALL FLOOR OUTWALL ROOF CEILING GROUNDFLOOR WINDOW" in capsys.readouterr().err
    assert main(base + ["--physics", "paper", "--u-values", "1", "0.04", "0.5", "0.3", "0.3", "0.04", "3"]) == 0
    assert main(base) == 0
    assert "ZONE" in capsys.readouterr().out
