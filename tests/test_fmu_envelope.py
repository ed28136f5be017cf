"""The envelope-physics FMU (OfficeSmall in Chicago) under both runtimes: a valid FMU, equal to the native
envelope model with embedded or given weather and with the schedules on or off, exact FMU states, and a
plausible free-floating building when given no inputs."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy import read_model_description

pytest.importorskip("pyenergyplus")

from bear_fmu.energyplus.envelope import load_envelope_building  # noqa: E402
from bear_fmu.fmu import FmuStepper, simulate  # noqa: E402
from bear_fmu.model import BuildingModel, ModelSettings, sensible_heat  # noqa: E402
from bear_fmu.model.envelope import SCHEDULES_KEY, SOLAR_KEY  # noqa: E402
from bear_fmu.model.gains import Schedules  # noqa: E402
from bear_fmu.weather import WeatherSeries, ground_temperatures, read_epw, resolve_weather  # noqa: E402
from fmu_build import build_fmu  # noqa: E402
from fmu_build.builder import RUNTIMES, prepare  # noqa: E402

from fmu_helpers import assert_valid_fmu, zone_names  # noqa: E402
from state_space import NodeHeatStep  # noqa: E402

BUILDING, CITY = "OfficeSmall", "Chicago"
DAY = 86400.0
WEEK = 7 * DAY
H = 3600.0
ENVELOPE = ModelSettings(physics="envelope")
T_START = 22.0  # the zones' default T_start (their target); the mass nodes then start there too


@pytest.fixture(scope="module")
def weather():
    """The Chicago weather and its ground temperatures, as the builder takes them."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        w = read_epw(resolve_weather(CITY).path)
    return w, ground_temperatures(w)


@pytest.fixture(scope="module")
def spec(weather):
    """OfficeSmall with its envelope data for Chicago (one EnergyPlus year run, then the user cache)."""
    w, ground = weather
    return load_envelope_building(BUILDING, w.path, ground12=ground, progress=False)


@pytest.fixture(scope="module")
def model(spec, weather):
    """The native envelope model the FMU must reproduce."""
    return BuildingModel(spec, ENVELOPE, time_zone=weather[0].time_zone)


@pytest.fixture(scope="module")
def fmus(spec, weather, tmp_path_factory):
    """runtime -> the envelope FMU of OfficeSmall in Chicago, each built once for the module."""
    folder = tmp_path_factory.mktemp("envelope-fmu")
    return {runtime: build_fmu(spec, weather[0], ENVELOPE, folder / f"{BUILDING}-{runtime}.fmu", runtime=runtime)
            for runtime in RUNTIMES}


@pytest.fixture(scope="module", params=RUNTIMES)
def fmu(request, fmus) -> Path:
    """The envelope FMU of each runtime in turn."""
    return fmus[request.param]


def _inputs(model: BuildingModel, times: np.ndarray, seed: int, weather: bool) -> pd.DataFrame:
    """Random but plausible heat, people and activity inputs (and weather inputs if asked) at the given times."""
    rng = np.random.default_rng(seed)
    n, m = len(times), model.n_zones
    data = {"activity": rng.uniform(80, 200, n)}
    if weather:
        sun = np.clip(np.sin((times / DAY - 0.25) * 2 * np.pi), 0, None)
        data.update({"T_out": -5 + 8 * np.sin(times / DAY * 2 * np.pi) + rng.normal(0, 1, n),
                     "T_ground": np.full(n, 4.0), "ghi": 400 * sun, "dni": 600 * sun * rng.uniform(0, 1, n),
                     "dhi": 120 * sun})
    for name in zone_names("occupants", m):
        data[name] = rng.integers(0, 5, n).astype(float)
    for name in zone_names("Q_hvac", m):
        data[name] = rng.uniform(-3000, 3000, n)
    for name in zone_names("Q_other", m):
        data[name] = rng.uniform(0, 500, n)
    return pd.DataFrame(data, index=times)


def _native(model: BuildingModel, inputs: pd.DataFrame, series: WeatherSeries | None, gains: bool = True,
            people: bool = True) -> np.ndarray:
    """Zone temperatures at every input time of the native model stepped as the FMU steps (node_heat + stepper):
    inputs held over [t, t+h), or the weather file (series) and the heat of the state ramping from t to t+h."""
    m = model.n_zones
    stepper = NodeHeatStep(model, H)
    x = np.full(model.n_states, T_START)
    rows = [x[:m].copy()]
    columns = {name: inputs[zone_names(name, m)].to_numpy() if zone_names(name, m)[0] in inputs else np.zeros(
        (len(inputs), m)) for name in ("occupants", "Q_hvac", "Q_other")}
    activity = inputs["activity"].to_numpy() if "activity" in inputs else np.full(len(inputs), 120.0)
    for k, t in enumerate(inputs.index.to_numpy()[:-1]):
        q_air = columns["Q_hvac"][k] + columns["Q_other"][k]
        occupants = columns["occupants"][k]
        if series is None:
            row = inputs.iloc[k]
            t_out, t_ground, ghi, dni, dhi = (row[c] for c in ("T_out", "T_ground", "ghi", "dni", "dhi"))
            q = model.node_heat(t, x, t_out, t_ground, ghi, dni, dhi, q_air=q_air, internal_gains=gains,
                                people=people)
            x = stepper.step(x, t_out, t_ground, ghi, q=q, activity=activity[k], occupants=occupants)
        else:
            x = stepper.ramped(t, x, series.at(t), series.at(t + H), q_air, activity[k], occupants, gains, people)
        rows.append(x[:m].copy())
    return np.array(rows)


def test_fmpy_validate_and_fmutool_check(fmu):
    assert_valid_fmu(fmu)


def test_envelope_variables(fmus, model):
    md = read_model_description(str(fmus["pythonfmu"]))
    variables = {v.name: v for v in md.modelVariables}
    assert [item.name for item in variables["physics"].declaredType.items] == ["paper", "classic", "envelope"]
    assert variables["physics"].start == "3"
    for name in ("scheduled_gains", "scheduled_occupants"):
        assert variables[name].causality == "parameter" and variables[name].start == "true", name
    assert "envelope" in variables["dni"].description and "envelope" in variables["dhi"].description
    assert "scheduled_occupants" in variables["zone[1].occupants"].description
    assert len([v for v in md.modelVariables if v.name.endswith(".T")]) == model.n_zones < model.n_states


@pytest.mark.parametrize("embedded", [True, False], ids=["embedded-weather", "weather-inputs"])
def test_fmu_equals_native_envelope_model_for_a_week(fmu, model, weather, embedded):
    times = np.arange(0.0, WEEK + H / 2, H)
    inputs = _inputs(model, times, seed=7, weather=not embedded)
    frame = simulate(fmu, inputs, stop=WEEK, step=H)
    expected = _native(model, inputs, WeatherSeries(*weather) if embedded else None)
    np.testing.assert_allclose(frame[zone_names("T", model.n_zones)].to_numpy(), expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize(("gains", "people"), [(False, True), (True, False)])
def test_scheduled_gains_and_occupants_switch_off(fmus, model, weather, gains, people):
    times = np.arange(0.0, 2 * DAY + H / 2, H)
    inputs = _inputs(model, times, seed=8, weather=False)
    frame = simulate(fmus["pythonfmu"], inputs, stop=2 * DAY, step=H,
                     start_values={"scheduled_gains": gains, "scheduled_occupants": people})
    expected = _native(model, inputs, WeatherSeries(*weather), gains, people)
    np.testing.assert_allclose(frame[zone_names("T", model.n_zones)].to_numpy(), expected, rtol=0, atol=1e-9)


def test_envelope_fmu_also_runs_the_paper_physics(fmus, spec, weather):
    paper = BuildingModel(spec, ModelSettings(physics="paper"), time_zone=weather[0].time_zone)
    times = np.arange(0.0, 2 * DAY + H / 2, H)
    inputs = _inputs(paper, times, seed=9, weather=True)
    frame = simulate(fmus["native"], inputs, stop=2 * DAY, step=H, start_values={"physics": "paper"})
    expected = _native(paper, inputs, None)
    np.testing.assert_allclose(frame[zone_names("T", paper.n_zones)].to_numpy(), expected, rtol=0, atol=1e-9)


def test_free_floating_building_without_inputs(fmu, model, weather, spec):
    # January in Chicago, nobody heating: the FMU plays its weather and schedules alone
    frame = simulate(fmu, stop=WEEK, step=H)
    times = frame.index.to_numpy()
    expected = _native(model, pd.DataFrame(index=times), WeatherSeries(*weather))
    temps = frame[zone_names("T", model.n_zones)].to_numpy()
    np.testing.assert_allclose(temps, expected, rtol=0, atol=1e-9)
    schedules = Schedules.from_dict(spec.extra[SCHEDULES_KEY])
    people = dict(zip([z.casefold() for z in schedules.zones], schedules.occupants.max(axis=0)))
    occupied = [i for i, zone in enumerate(model.zone_names) if people[zone.casefold()] > 0]
    assert 0 < len(occupied) < model.n_zones  # the attic holds nobody
    assert np.all((temps[:, occupied] > 5.0) & (temps[:, occupied] < 40.0))


@pytest.mark.parametrize("scheduled", [True, False])
def test_q_occ_is_the_occupants_heat_scheduled_and_input_together(fmu, model, scheduled):
    m = model.n_zones
    extra = (np.arange(m) % 3).astype(float)  # people beyond the scheduled ones
    start = 8 * DAY + 6 * H  # a morning of the second week, through the arrivals (people asserted below)
    names = zone_names("T", m) + zone_names("Q_occ", m)
    with FmuStepper(fmu, zone_names("occupants", m), names, start_values={"scheduled_occupants": scheduled},
                    start_time=start) as stepper:
        rows = np.array([stepper.step(H, extra).copy() for _ in range(6)])
    times = start + H * np.arange(1, 7)
    T, q_occ = rows[:, :m], rows[:, m:]
    # the inputs' people: BEAR's heat at the mean zone temperature; the scheduled ones: EnergyPlus's at the zone's
    inputs = extra * sensible_heat(120.0, T.mean(axis=1))[:, None]
    people = np.array([model.gains.people_heat(t, temps) for t, temps in zip(times, T)])
    assert people.max() > 100.0  # the schedule has people then
    np.testing.assert_allclose(q_occ, inputs + (people if scheduled else 0.0), rtol=1e-12, atol=1e-9)


def test_state_save_restore_covers_every_node(fmu, model):
    m = model.n_zones
    inputs = zone_names("Q_hvac", m)
    commands = np.random.default_rng(2).uniform(-2000, 2000, (96, m))
    outputs = zone_names("T", m)
    with FmuStepper(fmu, inputs, outputs) as stepper:
        for c in commands[:30]:
            stepper.step(H, c)
        saved = stepper.get_state()
        first = np.array([stepper.step(H, c).copy() for c in commands[30:]])
        stepper.set_state(saved)
        second = np.array([stepper.step(H, c).copy() for c in commands[30:]])
    assert np.array_equal(first, second)
    with FmuStepper(fmu, inputs, outputs, instance_name="fresh") as other:
        other.set_state(saved)
        assert np.array_equal(np.array([other.step(H, c).copy() for c in commands[30:]]), first)
    # the state holds every node: restored zone temperatures alone would not give the same future
    assert len(saved) > 8 * model.n_states


STATE_MAGIC = b"BEARFMU2"  # the slave's state (get_state): an 80-byte head from this magic on, then the states
STATE_HEAD = 80


def test_mass_nodes_start_between_the_zones_and_step_as_the_native_model(fmus, model, weather):
    m = model.n_zones
    starts = np.linspace(12.0, 27.0, m)
    with FmuStepper(fmus["native"], (), zone_names("T", m),
                    start_values=dict(zip(zone_names("T_start", m), starts))) as fmu:
        state = fmu.get_state()
        x0 = np.frombuffer(state, dtype=np.float64, count=model.n_states,
                           offset=state.index(STATE_MAGIC) + STATE_HEAD).copy()
        temps = np.array([fmu.step(H).copy() for _ in range(48)])
    assert np.array_equal(x0[:m], starts)
    assert np.all((x0[m:] >= starts.min() - 1e-9) & (x0[m:] <= starts.max() + 1e-9))
    assert len(np.unique(np.round(x0[m:], 6))) > m  # interzone elements lie between their zones
    stepper, series, x = NodeHeatStep(model, H), WeatherSeries(*weather), x0
    for k in range(48):
        # the embedded weather ramps over the step
        x = stepper.ramped(k * H, x, series.at(k * H), series.at((k + 1) * H), occupants=np.zeros(m))
        np.testing.assert_allclose(temps[k], x[:m], rtol=0, atol=1e-9)


def test_envelope_needs_its_data(shared_dir, spec, weather):
    table = shared_dir / "bear-reference" / "tables" / "ASHRAE901_OfficeSmall_STD2019_Tucson.table.htm"
    with pytest.raises(ValueError, match="table report"):
        prepare(table, weather[0], ENVELOPE)
    bare = dataclasses.replace(spec, extra={k: v for k, v in spec.extra.items() if k != SOLAR_KEY})
    with pytest.raises(ValueError, match=SOLAR_KEY):
        prepare(bare, weather[0], ENVELOPE)
    with pytest.raises(ValueError, match="made for the weather"):
        prepare(spec, "Hot_Dry", ENVELOPE)
    # without envelope data an FMU offers paper and classic only
    assert prepare(bare, weather[0], ModelSettings(physics="classic")).config["physics_names"] == ["paper", "classic"]
