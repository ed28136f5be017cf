"""The validation harness: protocols, traces, the FMU drive, metrics and reports, with real EnergyPlus runs (a week)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bear_fmu.energyplus.runner import (
    EnergyPlusError,
    idf_to_epjson,
    load_epjson,
    save_epjson,
)
from bear_fmu.model import BuildingModel, ModelSettings
from bear_fmu.validation.cases import Case, run_case
from bear_fmu.validation.cli import main_sweep, main_validate, sweep_command
from bear_fmu.validation.protocol_steps import parse_steps
from bear_fmu.cache import cache_dir
from bear_fmu.validation.sweep import ROWS_NAMESPACE, Matrix, code_digest
from bear_fmu.validation.compare import (
    FmuRun,
    _band_heat,
    compare,
    daily_swing,
    energy_comparison,
    fmu_inputs,
    g14,
    run_fmu,
    swing_ratio,
    temperature_metrics,
)
from bear_fmu.energyplus.protocols import (
    IDEAL_OBJECT,
    ControlSchedule,
    Period,
    Protocol,
    ProtocolError,
    control_file_frame,
    transform,
)
from bear_fmu.validation.traces import (
    Trace,
    TraceRequest,
    UnknownOutputVariableError,
    WeatherCoverageError,
    ZoneMismatchError,
    get_trace,
    run_trace,
    trace_dir,
)

WEEK = Period.parse("01-01:01-07")
SUMMER_WEEK = Period.parse("07-01:07-07")
pytestmark = pytest.mark.usefixtures("module_cache")  # traces and FMUs made here, never taken from an older code's


@pytest.fixture(scope="module")
def office_small_epjson(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The OfficeSmall prototype as an epJSON dict."""
    from bear_fmu.energyplus.prototypes import prototype_path

    return load_epjson(idf_to_epjson(prototype_path("OfficeSmall"), tmp_path_factory.mktemp("convert")))


@pytest.fixture(scope="module")
def week_case(tmp_path_factory: pytest.TempPathFactory):
    """The CI chain: a week of OfficeSmall in Chicago, free-float, through EnergyPlus, FMPy and the report."""
    out = tmp_path_factory.mktemp("report")
    case = Case("OfficeSmall", "Chicago", Protocol("free-float"), WEEK, physics=("paper", "classic"), warmup_days=1.0)
    return run_case(case, out), out


# ------------------------------------------------------------------------------------------ pure parts

def test_period_parsing_and_errors() -> None:
    p = Period.parse("01-01:12-31")
    assert (p.n_days, p.start_s, p.stop_s, p.n_steps(3600)) == (365, 0.0, 365 * 86400.0, 8760)
    assert Period.parse("07-01:07-07").start_s == 181 * 86400.0
    for bad in ("12-31:01-01", "02-29:03-01", "1-1", "01-01-12-31"):
        with pytest.raises(ProtocolError):
            Period.parse(bad)


def test_protocol_labels() -> None:
    assert Protocol.from_label("free-float-no-gains") == Protocol("free-float", internal_gains=False)
    assert Protocol.from_label("ideal-loads", 22, 22).to_dict() == {
        "name": "ideal-loads", "internal_gains": True, "heating_setpoint": 22, "cooling_setpoint": 22}
    with pytest.raises(ProtocolError, match="valid"):
        Protocol.from_label("floating")
    with pytest.raises(ProtocolError, match="heating setpoint"):
        Protocol("ideal-loads", heating=25, cooling=20)


def test_transforms_do_what_they_say(office_small_epjson: dict, tmp_path: Path) -> None:
    variables = ["Zone Mean Air Temperature"]
    ground = list(np.arange(12.0))
    free = transform(office_small_epjson, Protocol("free-float"), WEEK, 3600, ground, variables)
    kinds = set(free.model)
    assert not any(k.startswith(("AirLoopHVAC", "ZoneHVAC:", "ZoneControl:", "Coil:", "Fan:", "PlantLoop"))
                   for k in kinds)
    assert free.conditioned == ("CORE_ZN", "PERIMETER_ZN_1", "PERIMETER_ZN_2", "PERIMETER_ZN_3", "PERIMETER_ZN_4")
    assert free.model["Lights"] == office_small_epjson["Lights"]  # nothing else changed
    assert free.model["People"] == office_small_epjson["People"]
    run = next(iter(free.model["RunPeriod"].values()))
    assert (run["begin_month"], run["begin_day_of_month"], run["end_month"], run["end_day_of_month"]) == (1, 1, 1, 7)
    fc = next(iter(free.model["Site:GroundTemperature:FCfactorMethod"].values()))
    assert fc["march_ground_temperature"] == 2.0

    dark = transform(office_small_epjson, Protocol("free-float", internal_gains=False), WEEK, 3600, ground, variables)
    for kind in ("Lights", "ElectricEquipment"):
        assert {o["schedule_name"] for o in dark.model[kind].values()} == {"BEAR ALWAYS OFF"}

    ideal = transform(office_small_epjson, Protocol("ideal-loads"), WEEK, 3600, ground, variables)
    assert sorted(ideal.model["ZoneHVAC:IdealLoadsAirSystem"]) == [f"{IDEAL_OBJECT} {z}" for z in free.conditioned]
    assert len(ideal.model["ZoneControl:Thermostat"]) == 5

    q = pd.DataFrame({"CORE_ZN": np.r_[np.full(84, 1000.0), np.full(84, -500.0)]})
    control = ControlSchedule(q, 3600)
    same = transform(office_small_epjson, Protocol("same-control", control=control), WEEK, 3600, ground,
                     variables, control_csv=tmp_path / "control.csv")
    assert len(same.model["OtherEquipment"]) == 2  # a heating and a cooling object
    year = control_file_frame(control, WEEK)
    assert len(year) == 8760 and year["CORE_ZN heating"].sum() == 84000 and year["CORE_ZN cooling"].sum() == 42000
    with pytest.raises(ProtocolError, match="zones the model does not have"):
        bad = ControlSchedule(pd.DataFrame({"NOWHERE": np.zeros(168)}), 3600)
        transform(office_small_epjson, Protocol("same-control", control=bad), WEEK, 3600, ground, variables,
                  control_csv=tmp_path / "c.csv")


def test_metrics_known_values() -> None:
    ref = pd.DataFrame({"A": [20.0, 21.0, 22.0], "B": [10.0, 10.0, 10.0]})
    m = temperature_metrics(ref, ref + np.array([[1.0, -2.0], [1.0, 0.0], [1.0, 2.0]]))
    assert m.loc["A"].tolist() == pytest.approx([1.0, 1.0, 1.0, 1.0])
    assert m.loc["B"].tolist() == pytest.approx([np.sqrt(8 / 3), 4 / 3, 0.0, 2.0])
    assert m.loc["all", "bias"] == pytest.approx(0.5)
    nmbe, cv = g14(np.array([10.0, 20.0, 30.0]), np.array([8.0, 22.0, 24.0]))
    assert nmbe == pytest.approx(100 * 6 / (2 * 20)) and cv == pytest.approx(100 * np.sqrt(44 / 2) / 20)


def test_swing_ratio_and_load_cvrmse_known_values() -> None:
    day = np.sin(np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False))
    ref = pd.DataFrame({"A": np.tile(day, 3), "B": np.full(72, 20.0)})
    sim = pd.DataFrame({"A": 21.0 + 1.5 * np.tile(day, 3), "B": 20.0 + np.tile(day, 3)})
    assert daily_swing(ref.to_numpy(), 24) == pytest.approx([np.sqrt(0.5), 0.0])
    ratio = swing_ratio(ref, sim, 24)
    assert ratio[0] == pytest.approx(1.5) and np.isnan(ratio[1])  # B never swings in the reference
    with pytest.raises(ValueError, match="whole day"):
        daily_swing(ref.to_numpy()[:10], 24)
    # The load statistic is Guideline 14's on heating + cooling per step. A multiplied zone: EnergyPlus's rates
    # are all its copies' (an ApartmentMidRise middle-floor zone, x2, reports twice its neighbours' cooling
    # above and below at the same lights per copy), the FMU's zone is one copy, multiplied.
    time = np.arange(4) * 3600.0
    data = pd.DataFrame({"time": time, "Q_heat[Z]": [100.0, 0.0, 0.0, 50.0], "Q_cool[Z]": [0.0, 200.0, 100.0, 0.0]})
    trace = Trace(data, {"multipliers": {"Z": 2.0}, "step_s": 3600.0})
    run = FmuRun(["Z"], np.zeros((5, 1)), np.array([[80.0], [-220.0], [-100.0], [50.0]]))
    energy, _, _ = energy_comparison(trace, run, np.ones(4, dtype=bool))
    e, b = np.array([100.0, 200.0, 100.0, 50.0]), 2.0 * np.array([80.0, 220.0, 100.0, 50.0])
    assert (energy["load_hourly_nmbe"], energy["load_hourly_cvrmse"]) == pytest.approx(g14(e, b))
    # e - b = -60, -240, -100, -50 W; mean(e) 112.5 W
    assert energy["load_hourly_cvrmse"] == pytest.approx(100 * np.sqrt((60 ** 2 + 240 ** 2 + 100 ** 2 + 50 ** 2) / 3)
                                                         / 112.5)
    # At 15-minute steps the hourly statistics are of the hourly means; the energy is the steps' sum.
    quarter = pd.DataFrame({"time": np.arange(8) * 900.0, "Q_heat[Z]": [100.0, 300.0, 0.0, 0.0, 0.0, 0.0, 0.0, 40.0],
                            "Q_cool[Z]": np.zeros(8)})
    trace = Trace(quarter, {"multipliers": {"Z": 1.0}, "step_s": 900.0})
    run = FmuRun(["Z"], np.zeros((9, 1)), np.array([[100.0], [100.0], [0.0], [0.0], [0.0], [0.0], [40.0], [0.0]]))
    energy, _, _ = energy_comparison(trace, run, np.ones(8, dtype=bool))
    assert energy["heating_eplus_kWh"] == pytest.approx(440.0 * 900.0 / 3.6e6)
    assert energy["load_hourly_cvrmse"] == pytest.approx(g14(np.array([100.0, 10.0]), np.array([50.0, 10.0]))[1])


def test_band_heat_solves_coupled_zones_exactly() -> None:
    b = np.array([[1e-3, 2e-4], [2e-4, 1e-3]])  # K per W: each zone's heat warms the other too
    controlled = np.array([True, True])
    free = np.array([18.0, 21.0])
    q = _band_heat(free, b, controlled, 20.0, 24.0)
    assert q[1] == 0.0 and (free + b @ q)[0] == pytest.approx(20.0)
    # Cooling zone 1 to 24 C pulls zone 2 below 20 C: both end on a bound, solved together.
    free = np.array([30.0, 20.5])
    q = _band_heat(free, b, controlled, 20.0, 24.0)
    assert free + b @ q == pytest.approx([24.0, 20.0]) and q[0] < 0 < q[1]
    q = _band_heat(free, b, np.array([True, False]), 20.0, 24.0)  # an unconditioned zone gets nothing
    assert q[1] == 0.0


# --------------------------------------------------------------------------------- the chain, end to end

def test_ci_chain_week_of_office_small(week_case) -> None:
    result, out = week_case
    assert {p.name for p in out.iterdir()} >= {"report.md", "temperature.png", "scatter.png", "trace.csv",
                                                "trace.json"}
    report = (out / "report.md").read_text()
    assert "25.2" in report and "| all |" in report and "![zone temperatures](temperature.png)" in report
    assert str(out.parent) not in report and "site-packages" not in report  # file names only, no paths
    meta = json.loads((out / "trace.json").read_text())
    assert meta["energyplus_version"].startswith("25.2")
    assert meta["weather"]["file"] == "USA_IL_Chicago-OHare.Intl.AP.725300_TMY3.epw"
    assert len(meta["model"]["sha256"]) == 64 and meta["period"] == "01-01:01-07" and meta["step_s"] == 3600
    csv = pd.read_csv(out / "trace.csv")
    assert list(csv.columns) == list(meta["columns"]) and len(csv) == 168
    assert {"time", "T_out", "T_ground", "ghi", "dni", "dhi", "T[CORE_ZN]", "Q_solar[PERIMETER_ZN_1]",
            "Q_infiltration[ATTIC]", "Q_heat[CORE_ZN]"} <= set(csv.columns)
    assert csv["T_ground"].eq(meta["ground_temperatures"][0]).all()  # EnergyPlus sees the project's values
    for c in result.comparisons:
        assert np.isfinite(c.temperature.to_numpy()).all()
        assert c.temperature.index.tolist()[-1] == "all"


def test_free_float_has_no_hvac_and_no_gains_option_switches_them_off(week_case) -> None:
    trace = week_case[0].trace
    heat = trace.zone_frame("Q_heat").to_numpy()
    cool = trace.zone_frame("Q_cool").to_numpy()
    assert np.all(heat == 0) and np.all(cool == 0)
    assert trace.zone_frame("Q_lights").to_numpy().sum() > 0
    dark = run_trace(TraceRequest("OfficeSmall", "Chicago", Protocol("free-float", internal_gains=False), WEEK))
    assert dark.zone_frame("Q_lights").to_numpy().max() == 0
    assert dark.zone_frame("Q_equipment").to_numpy().max() == 0
    assert dark.zone_frame("occupants").to_numpy().max() > 0  # people stay: BEAR models them
    # Without the gains the offices run colder.
    assert dark.zone_frame("T")["CORE_ZN"].mean() < trace.zone_frame("T")["CORE_ZN"].mean() - 1.0


def test_ideal_loads_hold_setpoints_and_fmu_controller_too() -> None:
    case = Case("OfficeSmall", "Chicago", Protocol("ideal-loads"), SUMMER_WEEK, physics=("paper",), warmup_days=1.0)
    result = run_case(case)
    trace = result.trace
    T = trace.zone_frame("T", trace.conditioned).to_numpy()
    assert T.min() >= 20.0 - 0.1 and T.max() <= 24.0 + 0.1
    assert trace.zone_frame("Q_cool", trace.conditioned).to_numpy().sum() > 0
    c = result.comparisons[0]
    assert c.energy["band_miss_K"] < 1e-6
    assert c.energy["cooling_bear_kWh"] > 0 and c.monthly["month"].tolist() == [7]


def test_envelope_week_of_office_small_through_the_fmu() -> None:
    case = Case("OfficeSmall", "Chicago", Protocol("free-float"), WEEK, physics=("envelope",), warmup_days=1.0,
                spinup_days=3)
    c = run_case(case).comparisons[0]
    assert c.case["physics"] == "envelope" and c.case["spinup_days"] == 3
    t = c.temperature.loc["all"]
    assert np.isfinite(c.temperature.to_numpy()).all() and t["rmse"] < 3.0 and abs(t["bias"]) < 2.0
    row = c.summary()
    assert 0.3 < row["swing_min"] <= row["swing_max"] < 3.0


def test_harness_scores_the_fmu_itself_as_zero_and_an_offset_as_the_offset(week_case) -> None:
    from bear_fmu.energyplus.buildings import load_building
    from bear_fmu.weather import read_epw, resolve_weather
    from fmu_build import fmu_for

    result, _ = week_case
    trace = result.trace
    spec = load_building("OfficeSmall", progress=False)
    weather = resolve_weather("Chicago").path
    settings = ModelSettings(physics="paper", dt=3600)
    fmu = fmu_for(spec, weather, settings, ground=trace.meta["ground_temperatures"])
    tz = read_epw(weather).time_zone
    model = BuildingModel(spec, settings, time_zone=tz)
    zeros = np.zeros((len(trace.data), model.n_zones))
    run = run_fmu(fmu, trace, model, fmu_inputs(trace, model.zone_names, "paper", zeros))
    synthetic = trace.data.copy()
    for i, z in enumerate(model.zone_names):
        synthetic[f"T[{z}]"] = run.T_means[:, i]
    own = compare(Trace(synthetic, trace.meta), spec, settings, fmu, warmup_days=1.0, time_zone=tz)
    assert own.temperature.to_numpy().max() < 1e-9
    for z in model.zone_names:
        synthetic[f"T[{z}]"] -= 1.0  # EnergyPlus 1 K colder everywhere: the FMU is 1 K too warm
    shifted = compare(Trace(synthetic, trace.meta), spec, settings, fmu, warmup_days=1.0, time_zone=tz)
    for metric in ("rmse", "mae", "bias", "max_abs"):
        assert shifted.temperature[metric].to_numpy() == pytest.approx(1.0, abs=1e-9)


def test_trace_cache_and_sweep(week_case, tmp_path: Path) -> None:
    request = TraceRequest("OfficeSmall", "Chicago", Protocol("free-float"), WEEK)
    assert (trace_dir(request) / "trace.csv").is_file()  # the chain above stored it
    again = get_trace(request)
    pd.testing.assert_frame_equal(again.data, week_case[0].trace.data, check_exact=False, rtol=1e-5)
    code = main_sweep(["--buildings", "OfficeSmall", "--weathers", "Chicago", "--protocols", "free-float",
                       "--period", "01-01:01-07", "--warmup-days", "1", "--jobs", "1", "--no-figures",
                       "--no-reports", "--out", str(tmp_path)])
    assert code == 0
    summary = pd.read_csv(tmp_path / "summary.csv")
    # The one default physics: envelope where the model allows it, as in every other command.
    assert summary[["building", "protocol", "physics"]].values.tolist() == [["OfficeSmall", "free-float", "envelope"]]
    assert summary["error"].isna().all()
    # Each row carries its cost: the harness's own seconds and EnergyPlus's, as the trace recorded them.
    assert summary["zones"].tolist() == [len(again.zones)]
    assert summary["bear_seconds"].iloc[0] > 0.0
    assert summary["energyplus_seconds"].iloc[0] == pytest.approx(again.meta["energyplus_seconds"])
    assert "| OfficeSmall | Chicago | free-float | envelope |" in (tmp_path / "summary.md").read_text()
    # A second sweep of the same case with the same code resumes from the stored rows instead of running it
    # (the same seconds to the last digit: not measured again); a report needs the run, so it is not stored.
    assert list((cache_dir() / ROWS_NAMESPACE).glob(f"{trace_dir(request).name}-c{code_digest()}-*.json"))
    assert main_sweep(["--buildings", "OfficeSmall", "--weathers", "Chicago", "--protocols", "free-float",
                       "--period", "01-01:01-07", "--warmup-days", "1", "--jobs", "1", "--no-figures",
                       "--no-reports", "--out", str(tmp_path / "again")]) == 0
    resumed = pd.read_csv(tmp_path / "again" / "summary.csv")
    pd.testing.assert_frame_equal(resumed, summary)


# ------------------------------------------------------------------------------- failures explain themselves

def test_energyplus_fatal_error_shows_err_lines(office_small_epjson: dict, tmp_path: Path) -> None:
    broken = json.loads(json.dumps(office_small_epjson))
    next(iter(broken["People"].values()))["number_of_people_schedule_name"] = "NO SUCH SCHEDULE"
    model = save_epjson(broken, tmp_path / "broken.epJSON")
    with pytest.raises(EnergyPlusError) as info:
        run_trace(TraceRequest(model, "Chicago", Protocol("free-float"), WEEK))
    message = str(info.value)
    assert "Severe" in message and "NO SUCH SCHEDULE" in message and str(tmp_path) not in message


def test_unknown_output_variable_is_caught_by_a_short_probe() -> None:
    request = TraceRequest("OfficeSmall", "Chicago", Protocol("free-float"), Period.parse("01-01:12-31"),
                           extra_variables=("Zone Mean Air Temperatur",))
    with pytest.raises(UnknownOutputVariableError, match="did you mean: zone mean air temperature"):
        run_trace(request)


def test_weather_not_covering_the_period(tmp_path: Path) -> None:
    from bear_fmu.weather import resolve_weather

    source = resolve_weather("Chicago").path.read_text(encoding="latin-1")
    lines = source.splitlines()
    january = tmp_path / "january.epw"
    january.write_text("\n".join(lines[:8 + 31 * 24]) + "\n", encoding="latin-1")
    request = TraceRequest("OfficeSmall", january, Protocol("free-float"), Period.parse("01-01:02-28"))
    for make in (run_trace, get_trace):
        with pytest.raises(WeatherCoverageError, match=r"january.epw does not cover period 01-01:02-28.*02-01"):
            make(request)


def test_zones_that_do_not_match_the_fmu(week_case) -> None:
    from bear_fmu.energyplus.buildings import load_building

    retail = load_building("RetailStandalone", progress=False)
    request = TraceRequest("OfficeSmall", "Chicago", Protocol("ideal-loads"), Period.parse("01-01:12-31"))
    with pytest.raises(ZoneMismatchError, match="only in EnergyPlus.*CORE_ZN.*only in the FMU.*BACK_SPACE"):
        run_trace(request, expect_zones=retail)
    with pytest.raises(ZoneMismatchError):
        compare(week_case[0].trace, retail, ModelSettings(), Path("unused.fmu"))


def test_cli_validate_reports_bad_input(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main_validate(["--building", "OfficeSmall", "--weather", "Chicago", "--period", "12-31:01-01",
                          "--out", str(tmp_path)]) == 1
    assert "ends before it starts" in capsys.readouterr().err


def test_sweep_takes_a_step_per_protocol() -> None:
    protocols = ("free-float", "free-float-no-gains", "ideal-loads")
    matrix = Matrix(("OfficeSmall",), ("Chicago",), protocols, WEEK,
                    steps=parse_steps("free-float=3600,ideal-loads=900", 3600.0)[1])
    # a protocol's name covers its -no-gains variant
    assert [(c.protocol.label, c.step) for c in matrix.cases()] == [
        ("free-float", 3600.0), ("free-float-no-gains", 3600.0), ("ideal-loads", 900.0)]
    assert parse_steps("900", 3600.0) == (900.0, ())  # one step for every protocol
    assert parse_steps("900,free-float=3600", 3600.0) == (900.0, (("free-float", 3600.0),))
    own = Matrix(("OfficeSmall",), ("Chicago",), protocols, WEEK, steps=(("free-float-no-gains", 60.0),))
    assert [c.step for c in own.cases()] == [3600.0, 60.0, 3600.0]  # a label before its name and the common step
    # the existing callers' control_step still gives the protocols with HVAC theirs
    legacy = Matrix(("OfficeSmall",), ("Chicago",), ("free-float", "ideal-loads"), WEEK, control_step=900.0)
    assert [c.step for c in legacy.cases()] == [3600.0, 900.0]
    # the command that reruns a sweep gives each protocol its step, control_step included
    assert "--step 3600,ideal-loads=900 " in sweep_command(matrix)
    assert "--step 3600,ideal-loads=900 " in sweep_command(legacy)
    assert parse_steps("3600,ideal-loads=900", 3600.0) == (3600.0, (("ideal-loads", 900.0),))  # and it parses back


@pytest.mark.parametrize("step, named", [
    ("idea-loads=900", "step of 'idea-loads': no protocol has that name; valid: free-float, free-float-no-gains"),
    ("same-control=900", "step of same-control: the sweep runs no such protocol (its protocols: free-float, "
                         "ideal-loads)"),
    ("ideal-loads=0", "step of ideal-loads: 0 s; a step is a positive finite number of seconds"),
    ("ideal-loads=fast", "step of ideal-loads: 'fast' is no number; the step takes seconds for every protocol"),
    ("3600,900", "gives two steps for every protocol (3600 and 900)"),
    ("ideal-loads=900,ideal-loads=600", "step of ideal-loads given twice"),
])
def test_sweep_step_errors_name_what_is_wrong(step: str, named: str, capsys: pytest.CaptureFixture[str],
                                             tmp_path: Path) -> None:
    assert main_sweep(["--protocols", "free-float,ideal-loads", "--step", step, "--out", str(tmp_path)]) == 1
    assert named in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # refused before any case ran


@pytest.mark.parametrize("spinup", ["-3", "lots", "2.5"])
def test_sweep_refuses_a_spinup_that_is_no_day_count(spinup: str, capsys: pytest.CaptureFixture[str],
                                                    tmp_path: Path) -> None:
    """--spinup-days takes a whole number of days >= 0 or 'energyplus', and says so."""
    with pytest.raises(SystemExit):
        main_sweep(["--spinup-days", spinup, "--out", str(tmp_path)])
    assert "neither a whole number of days >= 0 nor 'energyplus'" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_sweep_command_keeps_the_energyplus_spinup() -> None:
    matrix = Matrix(("OfficeSmall",), ("Chicago",), ("free-float",), SUMMER_WEEK, spinup_days="energyplus")
    assert "--spinup-days energyplus " in sweep_command(matrix)


def test_same_control_imposes_the_given_heat_at_standard_time() -> None:
    hours = np.arange(SUMMER_WEEK.n_steps(3600))
    q = pd.DataFrame({"CORE_ZN": np.where(hours % 24 == 9, 3000.0, np.where(hours % 24 == 15, -2000.0, 0.0)),
                      "PERIMETER_ZN_1": np.full(len(hours), 500.0)})
    control = ControlSchedule(q, 3600)
    trace = run_trace(TraceRequest("OfficeSmall", "Chicago", Protocol("same-control", control=control), SUMMER_WEEK))
    # July runs on daylight-saving time in the prototypes: the heat still lands in its own (standard) hour.
    assert trace.data["Q_control[CORE_ZN]"].to_numpy() == pytest.approx(q["CORE_ZN"].to_numpy())
    assert trace.data["Q_control[PERIMETER_ZN_1]"].to_numpy() == pytest.approx(500.0)
    assert trace.data["Q_control[ATTIC]"].abs().max() == 0
    assert trace.zone_frame("Q_equipment").to_numpy().min() >= 0  # the control is not counted as equipment


def test_the_zones_energyplus_cannot_float_are_read_from_its_errors_and_held(tmp_path: Path) -> None:
    """Both of EnergyPlus's reports of a zone beyond its bounds name the zone; a free-float request then holds
    those zones (and only those) under ideal loads, the others floating."""
    from bear_fmu.energyplus.runner import EnergyPlusError
    from bear_fmu.validation.traces import prepare, runaway_zones

    lines = ['** Severe  ** Temperature (high) out of bounds (200.90] for zone="Kitchen_Flr_5", for surface="X"',
             '** Severe  ** CalcHeatBalanceInsideSurf: The temperature of 214576.80 C for zone="ICU_FLR_2", for '
             'surface="ICU_FLR_2_WALL_EAST"', '**   ~~~   ** ..is very far out of bounds during warmup.',
             '** Severe  ** CheckWarmupConvergence: Loads Initialization, Zone="BASEMENT" did not converge']
    error = EnergyPlusError("EnergyPlus failed", model="Hospital", returncode=1, err_lines=lines)
    assert runaway_zones(error) == {"KITCHEN_FLR_5", "ICU_FLR_2"}
    request = TraceRequest("OfficeSmall", "Chicago", Protocol("free-float"), SUMMER_WEEK)
    model, facts = prepare(request, tmp_path, held=("CORE_ZN",))
    ideal = model.get("ZoneHVAC:IdealLoadsAirSystem", {})
    assert len(ideal) == 1 and "CORE_ZN" in next(iter(ideal)) and facts["conditioned"] == ["CORE_ZN"]
    assert not prepare(request, tmp_path / "free")[0].get("ZoneHVAC:IdealLoadsAirSystem")
