"""The validation harness's ideal controller: its C loop (bear_step.c's bear_ideal_loads) against the numpy
per-step reference (validation.compare's loop over `_band_heat`) on real buildings, and the band it holds."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest

from bear_fmu.model import BuildingModel, ModelSettings
from bear_fmu.native import c_library
from bear_fmu.validation.compare import (MAX_HEAT_FLOW, controlled_run, fmu_inputs, ideal_control, run_fmu,
                                        zone_variables)
from bear_fmu.validation.traces import Trace
from bear_fmu.weather import read_epw, resample_hourly, resolve_weather

CITY = "Chicago"
STEP = 900.0
START_DAY, DAYS = 110, 12  # late April: heated nights, cooled afternoons
HEATING, COOLING = 20.0, 24.0
PARITY_RTOL = 1e-9  # of the largest heat: the two differ by the order of their sums and solves only

pytestmark = pytest.mark.skipif(c_library() is None, reason="the C step was not built with this install")


def _quiet(fn, *args, **kwargs):
    """fn's result without its weather-fallback warnings."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*args, **kwargs)


def _model(building: str, physics: str) -> BuildingModel:
    """The building under a physics (envelope: its EnergyPlus data for the city, one year run then cached)."""
    from bear_fmu.energyplus.buildings import load_building
    from bear_fmu.energyplus.envelope import load_envelope_building

    spec = (_quiet(load_envelope_building, building, CITY, progress=False) if physics == "envelope"
            else load_building(building, progress=False))
    return BuildingModel(spec, ModelSettings(physics=physics, dt=STEP, max_power=MAX_HEAT_FLOW))


def _trace(model: BuildingModel) -> Trace:
    """A trace-shaped table of the city's weather over the test's days at STEP, with occupants and gains by
    day (the controller reads only these), every zone but the last conditioned."""
    epw = _quiet(read_epw, resolve_weather(CITY).path)
    k = np.arange(DAYS * round(86400.0 / STEP)) + START_DAY * round(86400.0 / STEP)
    time = k * STEP
    day = ((time % 86400.0 >= 8 * 3600.0) & (time % 86400.0 < 18 * 3600.0)).astype(float)
    data = {"time": time, "T_ground": np.full(len(k), 10.0), "activity": np.full(len(k), 120.0)}
    for name, column in (("T_out", "dry_bulb"), ("ghi", "ghi"), ("dni", "dni"), ("dhi", "dhi")):
        data[name] = resample_hourly(epw.data[column].to_numpy(), STEP)[k]
    zones = model.zone_names
    for i, z in enumerate(zones):
        data[f"occupants[{z}]"] = 2.0 * (i + 1) * day
        data[f"Q_lights[{z}]"] = 400.0 * day
        data[f"Q_equipment[{z}]"] = 150.0 * (i % 3) * day + 50.0
    meta = {"step_s": STEP, "zones": zones, "conditioned": zones[:-1], "protocol": {"name": "ideal-loads"},
            "initial_temperatures": {z: 18.0 + 0.5 * i for i, z in enumerate(zones)}}
    return Trace(pd.DataFrame(data), meta)


@pytest.mark.parametrize("building, physics", [("OfficeSmall", "envelope"), ("OfficeMedium", "paper")])
def test_the_c_controller_equals_the_numpy_reference_and_holds_the_band(building, physics):
    """On a real building (the envelope's airflow share, or 18 coupled paper zones), the C loop's heat equals the
    numpy per-step solve's to round-off, with and without an active window; stepping the numpy model with that
    heat keeps every conditioned zone in the band, on a bound where it acts, and the last zone floats."""
    model = _model(building, physics)
    trace = _trace(model)
    m = model.n_zones
    inputs = fmu_inputs(trace, model.zone_names, physics, np.zeros((len(trace.data), m)))
    hour = (inputs.index.to_numpy() % 86400.0) / 3600.0
    for active in ((hour >= 6.0) & (hour < 20.0), None):  # the last: every step, held below
        args = (model, trace, inputs, trace.conditioned, HEATING, COOLING, active)
        reference = ideal_control(*args, backend="numpy")
        fast = ideal_control(*args, backend="c")
        scale = np.abs(reference).max()
        assert scale > 100.0 and (reference > 1.0).any() and (reference < -1.0).any()  # heats and cools
        assert np.abs(fast - reference).max() <= PARITY_RTOL * scale
        assert not fast[:, -1].any()
        if active is not None:
            assert not fast[~active].any() and fast[active].any()
    # The heat does what it says: the numpy model stepped with it stays in the band, on a bound when heated/cooled.
    step = model.stepper(STEP)
    x = model.state_from_zones(np.array([trace.meta["initial_temperatures"][z] for z in model.zone_names]))
    q_other = inputs[zone_variables("Q_other", m)].to_numpy()
    occupants = inputs[zone_variables("occupants", m)].to_numpy()
    site = inputs[["T_out", "T_ground", "ghi", "dni", "dhi", "activity"]].to_numpy()
    ends = np.empty((len(inputs), m))
    for k, t in enumerate(inputs.index.to_numpy()):
        t_out, t_ground, ghi, dni, dhi, activity = site[k]
        x = step.step(t, x, t_out, t_ground, ghi, dni, dhi, q_other[k] + fast[k], activity, occupants[k])
        ends[k] = x[:m]
    held = ends[:, :-1]
    assert held.min() >= HEATING - 1e-6 and held.max() <= COOLING + 1e-6
    acting = fast[:, :-1] != 0.0
    on_bound = np.minimum(np.abs(held - HEATING), np.abs(held - COOLING))
    assert acting.any() and on_bound[acting].max() < 1e-6
    assert ends[:, -1].max() - ends[:, -1].min() > 1.0  # the unconditioned zone floats


@pytest.mark.parametrize("physics", ["envelope", "paper"])
def test_the_controller_stepping_with_the_c_fmu_gives_the_two_pass_run(physics, monkeypatch):
    """`controlled_run` (the heat of each step from the c FMU's own state, the FMU stepped once a step) gives the
    heat and temperatures of the controller's own pass followed by the FMU's run on its heat, to round-off; a
    building below LOCKSTEP_MIN_ENTRIES and a pythonfmu FMU are left to the two passes (None)."""
    from fmu_build import fmu_for

    from bear_fmu.validation import compare as compare_module

    building = "OfficeSmall"
    model = _model(building, physics)
    trace = _trace(model)
    m = model.n_zones
    inputs = fmu_inputs(trace, model.zone_names, physics, np.zeros((len(trace.data), m)), spinup_days=1)
    fmu = fmu_for(model.building, resolve_weather(CITY).path, model.settings, runtime="c")
    q = ideal_control(model, trace, inputs, trace.conditioned, HEATING, COOLING, spinup_days=1)
    two = inputs.copy()
    two[zone_variables("Q_hvac", m)] = q
    reference = run_fmu(fmu, trace, model, two, spinup_days=1)
    assert controlled_run(fmu, trace, model, inputs.copy(), trace.conditioned, HEATING, COOLING) is None  # small
    monkeypatch.setattr(compare_module, "LOCKSTEP_MIN_ENTRIES", 0)
    one = controlled_run(fmu, trace, model, inputs.copy(), trace.conditioned, HEATING, COOLING, spinup_days=1)
    scale = np.abs(reference.q_hvac).max()
    assert scale > 100.0 and (reference.q_hvac < -1.0).any()
    assert np.abs(one.q_hvac - reference.q_hvac).max() <= PARITY_RTOL * scale
    assert np.abs(one.T_ends - reference.T_ends).max() <= 1e-9
    python_fmu = fmu_for(model.building, resolve_weather(CITY).path, model.settings, runtime="pythonfmu")
    assert controlled_run(python_fmu, trace, model, inputs.copy(), trace.conditioned, HEATING, COOLING) is None


def test_a_controlled_input_that_is_no_column_of_the_table_is_refused():
    """simulate_steps' controller in the loop: an input it names that the table lacks is refused before the FMU
    is instantiated, the name and the table's columns in the message."""
    from fmu_build import fmu_for

    from bear_fmu.fmu import simulate_steps

    model = _model("OfficeSmall", "paper")
    trace = _trace(model)
    inputs = fmu_inputs(trace, model.zone_names, "paper", np.zeros((len(trace.data), model.n_zones)))
    fmu = fmu_for(model.building, resolve_weather(CITY).path, model.settings, runtime="c")
    with pytest.raises(ValueError, match=r"controlled inputs \['zone\[1\]\.Q_heat'\] are no columns.*T_out"):
        simulate_steps(fmu, inputs, STEP, controlled=["zone[1].Q_heat"], control=lambda k, stepper: np.zeros(1))
