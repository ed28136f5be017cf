"""Drive the BEAR FMU (through FMPy) on an EnergyPlus trace's inputs and measure the distance between the two.

Inputs the FMU gets, per step k (held over [t_k, t_k + step), the FMU's zero-order hold): the trace's T_out,
T_ground, ghi, dni, dhi and activity; per zone, occupants; Q_other = lights + equipment heat under the paper's
physics, 0 under BEAR-classic (BEAR has no such gains); Q_hvac = 0 (free-float), the imposed heat flow (same-
control), or the ideal controller's heat (ideal-loads). Under the envelope physics the FMU plays its
building's own schedules (lights and equipment when the protocol keeps them, `scheduled_gains`; occupants,
`scheduled_occupants`), so occupants and Q_other are 0. Initial zone temperatures are the trace's, or one
start temperature for all (EnergyPlus's 23 C before its warm-up); envelope mass nodes at conduction equilibrium
with them, `BuildingModel.state_from_zones`. A spin-up of `spinup_days` (EnergyPlus's warm-up: its first day
repeated) runs the period's first day's inputs that many times before the period, with the FMU's warmup_days
set to them, so that its schedules, sun and embedded weather are the first day's too (`boundary.warmup_time`). EnergyPlus reports step means, the FMU states at step ends: the FMU's value of step k is the mean
of its temperatures at t_k and t_k+1 (trapezoid), so both sides are means over the same interval.

Temperature metrics (degC), error = FMU - EnergyPlus: RMSE, MAE, bias (mean error), max |error|, per zone and
over all zones. Energy (ideal-loads), with E = EnergyPlus and B = BEAR heating or cooling per month or hour
(kWh; the FMU's heat of a multiplied zone, one copy's, times its multiplier; a step shorter than an hour is
averaged per hour): NMBE = sum(E - B) / ((n - p) mean(E)), CV(RMSE) = sqrt(sum((E - B)^2) / (n - p)) / mean(E),
in % with p = 1, as in ASHRAE Guideline 14 (positive NMBE: BEAR under-predicts); the same per hour of the
total sensible load (heating + cooling). Daily swing ratio per zone: the model's mean
within-day standard deviation of the temperature over EnergyPlus's (the zones that float: under ideal loads,
those without a thermostat). The first `warmup_days` of the period are left out of the temperature metrics, the
first `energy_warmup_days` (default none) of the energy figures.

The ideal controller: at each step, with the native BEAR model (the FMU's own code) on the FMU's input table
(spin-up included), the heat flows that bring every conditioned zone whose free response leaves
[heating, cooling] back to the nearest bound at the step's end, solved jointly for the coupled zones (x' is
linear in Q; under the envelope physics the heat enters through `node_heat`, scaled by its airflow term). Unlimited, like EnergyPlus's ideal
loads with no limits: the FMU is built with max_power at 1 MW per zone (cases.run_case), which bounds its
Q_hvac (the FMU declares and enforces max_power * ac_map). The heat is then applied
through the FMU, and the temperatures and energy reported are the FMU run's. The controller's per-step loop is
numpy here (`_band_heat`, the reference) and C where the C step is built (bear_step.c's bear_ideal_loads, the
same operations: tests/test_ideal_control.py); the FMU is stepped through the table with raw FMI calls
(`bear_fmu.fmu.simulate_steps`, the run FMPy's simulate_fmu makes of it). With a c-runtime FMU and the C step
built, the controller of a large building steps with the FMU instead (`controlled_run`, LOCKSTEP_MIN_ENTRIES):
each step's heat from the FMU's own state (its serialised x), so that the building is stepped once a step (by
the FMU), not twice; the same heat to round-off.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bear_fmu.model import BuildingModel, BuildingSpec, ModelSettings
from bear_fmu.model.boundary import warmup_time
from bear_fmu.native import CStep, stepper
from bear_fmu.validation.traces import SITE_COLUMNS, Trace, check_zones

MAX_HEAT_FLOW = 1.0e6  # W per zone: the max_power of the FMUs that follow a controller (unlimited in effect)
G14_P = 1  # Guideline 14's number of model parameters in its n - p degrees of freedom
J_PER_KWH = 3.6e6
DAY_S = 86400.0
HOUR_S = 3600.0
SCHEDULED_PHYSICS = ("envelope",)  # physics whose FMU plays the building's own gains and occupants schedules
TEMPERATURE_METRICS = ("rmse", "mae", "bias", "max_abs")
SITE_INPUTS = tuple(SITE_COLUMNS)  # the trace's site columns: the FMU's weather and activity inputs, same names
BAND_TOLERANCE = 1e-9  # K: how far past the band a zone left out of the ideal controller's solve may end
# Entries of a building's compact transition (n x (2n + 4)) from which the controller steps with the FMU: from
# about 2 MB, beyond a core's L2 cache, the product saved costs more than the 30 to 40 us a step of Python that
# stepping together adds (a year of ideal loads at 900 s in two passes / in one, side by side: OfficeSmall, 76
# states, 1.0..1.4 / 1.7..2.3 s; OfficeMedium, 230 states, 4.1..4.4 / 3.9..5.0 s; SchoolPrimary, 387 states,
# 7.0..7.8 / 6.1..6.5 s; OutPatientHealthCare, 1,875 states, about 330 / 140 s).
LOCKSTEP_MIN_ENTRIES = 250_000


def zone_variables(field_name: str, m: int) -> list[str]:
    """The FMU's per-zone variable names of one field (inputs or outputs), zones numbered from 1."""
    return [f"zone[{i + 1}].{field_name}" for i in range(m)]


@dataclass(frozen=True)
class FmuRun:
    """An FMU run on a trace: zone temperatures at step ends (n+1 rows, degC) and the heat applied (n rows, W)."""

    zones: list[str]
    T_ends: np.ndarray
    q_hvac: np.ndarray

    @property
    def T_means(self) -> np.ndarray:
        """Step means of the zone temperatures (trapezoid of the step's ends), (n, zones) in degC."""
        return 0.5 * (self.T_ends[:-1] + self.T_ends[1:])


def other_gains(trace: Trace, zones: list[str], physics: str) -> np.ndarray:
    """Q_other per step and zone (W): lights + equipment (paper physics) or zeros (classic BEAR; envelope, whose
    FMU plays its own schedules)."""
    if physics in SCHEDULED_PHYSICS or physics == "classic":
        return np.zeros((len(trace.data), len(zones)))
    return trace.zone_frame("Q_lights", zones).to_numpy() + trace.zone_frame("Q_equipment", zones).to_numpy()


def fmu_inputs(trace: Trace, zones: list[str], physics: str, q_hvac: np.ndarray, spinup_days: int = 0
               ) -> pd.DataFrame:
    """The FMU's input table, indexed by step start (s): one column per FMU input, zones numbered in `zones`
    order (from 1); `spinup_days` copies of the first day's rows come first, at the times before the period."""
    d = trace.data
    cols: dict[str, Any] = {}
    for name in SITE_INPUTS:
        cols[name] = d[name].to_numpy(dtype=float)
    occupants = trace.zone_frame("occupants", zones).to_numpy()
    if physics in SCHEDULED_PHYSICS:
        occupants = np.zeros_like(occupants)
    q_other = other_gains(trace, zones, physics)
    for i, _ in enumerate(zones):
        cols[f"zone[{i + 1}].occupants"] = occupants[:, i]
        cols[f"zone[{i + 1}].Q_other"] = q_other[:, i]
        cols[f"zone[{i + 1}].Q_hvac"] = q_hvac[:, i]
    time = d["time"].to_numpy(dtype=float)
    table = pd.DataFrame(cols, index=pd.Index(time, name="time"))
    if spinup_days <= 0:
        return table
    per_day = round(DAY_S / trace.step)
    if len(table) < per_day:
        raise ValueError(f"a spin-up repeats the period's first day; the period has {len(table)} steps only")
    first = table.iloc[:per_day]
    spin = pd.concat([first] * spinup_days)
    spin.index = pd.Index(time[0] - spinup_days * DAY_S + trace.step * np.arange(len(spin)), name="time")
    return pd.concat([spin, table])


def start_temperatures(trace: Trace, zones: list[str], start_temperature: float | None = None) -> np.ndarray:
    """The zones' start temperatures (degC): `start_temperature` in every zone, or (None) the trace's first."""
    if start_temperature is not None:
        return np.full(len(zones), float(start_temperature))
    return np.array([trace.meta["initial_temperatures"][z] for z in zones], dtype=float)


def fmu_start_values(trace: Trace, zones: list[str], physics: str, spinup_days: int = 0,
                     start_temperature: float | None = None) -> dict[str, Any]:
    """The FMU's start values of a run: trace weather, initial zone temperatures (`start_temperatures`), the
    warm-up days of a spin-up of `spinup_days`, the envelope's schedules."""
    values: dict[str, Any] = {"use_embedded_weather": False, "warmup_days": int(spinup_days)}
    for i, t in enumerate(start_temperatures(trace, zones, start_temperature)):
        values[f"zone[{i + 1}].T_start"] = float(t)
    if physics in SCHEDULED_PHYSICS:
        values["scheduled_gains"] = bool(trace.meta["protocol"].get("internal_gains", True))
        values["scheduled_occupants"] = True
    return values


class NativeStep:
    """The native model (the FMU's own code) stepped on an FMU input table: the free step, and the zones' response
    to their air nodes' heat; backend as `bear_fmu.native.stepper`'s."""

    def __init__(self, model: BuildingModel, inputs: pd.DataFrame, step: float, scheduled_gains: bool = True,
                 spinup_days: int = 0, backend: str = "auto"):
        self.model, self.gains = model, scheduled_gains
        m = model.n_zones
        self.step = stepper(model, step, backend)
        start = float(inputs.index[0])  # the model's clock of each row, as the FMU's warm-up folds it
        self.time = np.array([warmup_time(t, start, spinup_days) for t in inputs.index.to_numpy(dtype=float)])
        self.weather = inputs[list(SITE_INPUTS)].to_numpy(dtype=float)
        self.occupants = inputs[zone_variables("occupants", m)].to_numpy(dtype=float)
        self.q_other = inputs[zone_variables("Q_other", m)].to_numpy(dtype=float)

    def free(self, k: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(state at the end of step k without HVAC, the zones' air temperature change per W of heat at each
        zone's air node, (m, m): `Step.response`)."""
        t_out, t_ground, ghi, dni, dhi, activity = self.weather[k]
        return self.step.response(self.time[k], x, t_out, t_ground, ghi, dni, dhi, self.q_other[k], activity,
                                  self.occupants[k], internal_gains=self.gains, air_rows=True)

    def heated(self, k: int, x: np.ndarray, q: np.ndarray) -> np.ndarray:
        """The state at the end of step k with q (W per zone) more heat at the air nodes."""
        t_out, t_ground, ghi, dni, dhi, activity = self.weather[k]
        return self.step.step(self.time[k], x, t_out, t_ground, ghi, dni, dhi, self.q_other[k] + q, activity,
                              self.occupants[k], internal_gains=self.gains)


def ideal_control(model: BuildingModel, trace: Trace, inputs: pd.DataFrame, conditioned: list[str], heating: float,
                  cooling: float, active: np.ndarray | None = None, spinup_days: int = 0,
                  start_temperature: float | None = None, backend: str = "auto") -> np.ndarray:
    """Per row of the FMU input table and zone (state order) the heat (W, + heating) that keeps conditioned zones
    in [heating, cooling] (degC); `active` (a flag per row) limits the control to some steps (elsewhere they
    float); the table's spin-up days and start temperature as the FMU run's (`fmu_start_values`). backend:
    "numpy" runs the readable per-step loop below on the numpy step; "c" and "auto" (where the C step is built)
    the same loop in C (bear_step.c's bear_ideal_loads), equal to round-off."""
    zones = model.zone_names
    m = model.n_zones
    native = NativeStep(model, inputs, trace.step, bool(trace.meta["protocol"].get("internal_gains", True)),
                        spinup_days, backend)
    controlled = np.array([z in set(conditioned) for z in zones])
    x = model.state_from_zones(start_temperatures(trace, zones, start_temperature))  # as the FMU starts
    on = np.ones(len(inputs), dtype=bool) if active is None else np.asarray(active, dtype=bool)
    if isinstance(native.step, CStep):
        return native.step.kernel.ideal_loads(trace.step, native.time, x, native.weather, native.q_other,
                                              native.occupants, native.gains, native.step.response_rows,
                                              controlled, heating, cooling, on)
    q = np.zeros((len(inputs), m))
    for k in range(len(inputs)):
        free, response = native.free(k, x)
        if on[k]:
            q[k] = _band_heat(free[:m], response, controlled, heating, cooling)
        x = native.heated(k, x, q[k]) if q[k].any() else free
    return q


def controlled_run(fmu_path: Path, trace: Trace, model: BuildingModel, inputs: pd.DataFrame, conditioned: list[str],
                   heating: float, cooling: float, spinup_days: int = 0,
                   start_temperature: float | None = None) -> FmuRun | None:
    """`ideal_control` and `run_fmu` in one pass: the FMU stepped through the input table with, at every step, the
    ideal controller's heat (bear_ideal_heat, `ideal_control`'s step) from the FMU's own state; None unless the
    FMU is the c runtime's, the C step is built and the building is large enough to gain (LOCKSTEP_MIN_ENTRIES)."""
    from fmu_build.c_runtime import is_c_runtime, state_vector

    from bear_fmu.fmu import simulate_steps

    n = model.n_states
    if n * (2 * n + 4) < LOCKSTEP_MIN_ENTRIES or not is_c_runtime(fmu_path):
        return None
    zones = model.zone_names
    m = model.n_zones
    native = NativeStep(model, inputs, trace.step, bool(trace.meta["protocol"].get("internal_gains", True)),
                        spinup_days, "auto")
    if not isinstance(native.step, CStep):
        return None
    flags = np.array([z in set(conditioned) for z in zones])
    heat = native.step.kernel.ideal_heat(trace.step, native.time, native.weather, native.q_other, native.occupants,
                                         native.gains, native.step.response_rows, flags, heating, cooling)
    q = np.zeros((len(inputs), m))

    def control(k: int, fmu) -> np.ndarray:
        """Step k's heat (W per zone) from the FMU's state before it."""
        x = state_vector(fmu.serialized_state())
        if len(x) != n:
            raise ValueError(f"the FMU's state has {len(x)} entries, the model {n}: not its FMU")
        q[k] = heat(k, x)
        return q[k]

    rows = len(trace.data)
    start_values = fmu_start_values(trace, zones, model.settings.physics, spinup_days, start_temperature)
    hvac = zone_variables("Q_hvac", m)
    T = simulate_steps(fmu_path, inputs, trace.step, start_values, zone_variables("T", m), control, hvac)
    inputs[hvac] = q
    return FmuRun(zones, T[-(rows + 1):], q[-rows:])


def _band_heat(free: np.ndarray, b: np.ndarray, controlled: np.ndarray, heating: float, cooling: float) -> np.ndarray:
    """Heat (W) putting the controlled zones at the band's nearest bound where their free end-of-step
    temperature leaves it (coupled zones solved together); zero elsewhere."""
    q = np.zeros(len(free))
    active = controlled & ((free < heating) | (free > cooling))
    target = np.where(free < heating, heating, cooling)
    # Heating one zone warms its neighbours: re-check the others until no controlled zone is out of band.
    for _ in range(len(free) + 1):
        q[:] = 0.0
        if not active.any():
            return q
        idx = np.flatnonzero(active)
        q[idx] = np.linalg.solve(b[np.ix_(idx, idx)], target[idx] - free[idx])
        after = free + b @ q
        out = controlled & ~active & ((after < heating - BAND_TOLERANCE) | (after > cooling + BAND_TOLERANCE))
        if not out.any():
            return q
        target[out] = np.where(after[out] < heating, heating, cooling)
        active |= out
    return q


def run_fmu(fmu_path: Path, trace: Trace, model: BuildingModel, inputs: pd.DataFrame, spinup_days: int = 0,
            start_temperature: float | None = None) -> FmuRun:
    """Step the FMU through an input table (`spinup_days` of spin-up rows first; the start temperature as
    `fmu_start_values`'s); the period's zone temperatures and HVAC heat, zones in the model's state order."""
    from bear_fmu.fmu import simulate_steps

    zones = model.zone_names
    n = len(trace.data)
    start_values = fmu_start_values(trace, zones, model.settings.physics, spinup_days, start_temperature)
    T = simulate_steps(fmu_path, inputs, trace.step, start_values, zone_variables("T", len(zones)))
    q = inputs[zone_variables("Q_hvac", len(zones))].to_numpy(dtype=float)
    return FmuRun(zones, T[-(n + 1):], q[-n:])


# -------------------------------------------------------------------------------------------------------
# Metrics

def temperature_metrics(reference: pd.DataFrame, simulated: pd.DataFrame) -> pd.DataFrame:
    """RMSE, MAE, bias and max |error| (degC) of simulated - reference, per column and over all ('all')."""
    err = simulated.to_numpy(dtype=float) - reference.to_numpy(dtype=float)
    rows = {}
    for name, e in [*zip(reference.columns, err.T), ("all", err.ravel())]:
        rows[name] = {"rmse": float(np.sqrt(np.mean(e ** 2))), "mae": float(np.mean(np.abs(e))),
                      "bias": float(np.mean(e)), "max_abs": float(np.max(np.abs(e)))}
    return pd.DataFrame.from_dict(rows, orient="index")[list(TEMPERATURE_METRICS)]


def daily_swing(values: np.ndarray, per_day: int) -> np.ndarray:
    """Mean within-day standard deviation per column (K) of whole days of `per_day` rows."""
    values = np.asarray(values, dtype=float)
    days = len(values) // per_day
    if days == 0:
        raise ValueError(f"a daily swing needs a whole day ({per_day} steps), got {len(values)}")
    return values[: days * per_day].reshape(days, per_day, -1).std(axis=1).mean(axis=0)


def swing_ratio(reference: pd.DataFrame, simulated: pd.DataFrame, per_day: int) -> np.ndarray:
    """Per column, the simulated mean daily swing over the reference's (NaN where the reference has none)."""
    ref = daily_swing(reference.to_numpy(), per_day)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ref > 0, daily_swing(simulated.to_numpy(), per_day) / ref, np.nan)


def g14(measured: np.ndarray, simulated: np.ndarray, p: int = G14_P) -> tuple[float, float]:
    """(NMBE %, CV(RMSE) %) of simulated against measured, ASHRAE Guideline 14 style (NaN if mean is 0)."""
    e = np.asarray(measured, dtype=float) - np.asarray(simulated, dtype=float)
    mean = float(np.mean(measured))
    dof = len(e) - p
    if mean == 0 or dof <= 0:
        return float("nan"), float("nan")
    return 100.0 * float(e.sum()) / (dof * mean), 100.0 * float(np.sqrt((e ** 2).sum() / dof)) / mean


@dataclass
class Comparison:
    """The result of one case: metadata, temperature metrics, and energy (ideal-loads only), with the series."""

    case: dict[str, Any]
    temperature: pd.DataFrame
    series: pd.DataFrame  # time, and per zone E+ and FMU temperatures ("T_eplus[Z]", "T_fmu[Z]")
    energy: dict[str, Any] | None = None
    monthly: pd.DataFrame | None = None  # kWh: month, heating/cooling, EnergyPlus and BEAR
    hvac: pd.DataFrame | None = None  # per step building totals (W): heating/cooling, EnergyPlus and BEAR
    notes: list[str] = field(default_factory=list)
    swing: pd.Series | None = None  # per zone: daily swing ratio (NaN for zones held by a thermostat)

    def summary(self) -> dict[str, Any]:
        """One flat row for a summary table."""
        row = dict(self.case)
        row.update({f"T_{k}": float(self.temperature.loc["all", k]) for k in TEMPERATURE_METRICS})
        swing = np.full(1, np.nan) if self.swing is None else self.swing.to_numpy(dtype=float)
        floating = bool(np.isfinite(swing).any())
        row["swing_min"] = float(np.nanmin(swing)) if floating else float("nan")
        row["swing_max"] = float(np.nanmax(swing)) if floating else float("nan")
        zones = self.temperature.drop(index="all")
        if len(zones):  # the zone whose temperature misses EnergyPlus's most (RMSE), by its EnergyPlus name
            row["worst_zone"] = str(zones["rmse"].idxmax())
            row["worst_zone_rmse"] = float(zones["rmse"].max())
            row["worst_zone_bias"] = float(zones.loc[row["worst_zone"], "bias"])
        if self.energy is not None:
            row.update(self.energy)
        return row


def energy_comparison(trace: Trace, run: FmuRun, keep: np.ndarray) -> tuple[dict[str, Any], pd.DataFrame, pd.DataFrame]:
    """Annual figures and G14 statistics, the monthly table (kWh) and the per-step totals (W)."""
    zones = run.zones
    mult = np.array([trace.meta["multipliers"].get(z, 1.0) for z in zones])
    # EnergyPlus's HVAC rates of a multiplied zone are those of all its copies already; the FMU's zone is one.
    e_heat = trace.zone_frame("Q_heat", zones).to_numpy().sum(axis=1)
    e_cool = trace.zone_frame("Q_cool", zones).to_numpy().sum(axis=1)
    b_heat = np.maximum(run.q_hvac, 0.0) @ mult
    b_cool = np.maximum(-run.q_hvac, 0.0) @ mult
    hvac = pd.DataFrame({"time": trace.data["time"].to_numpy(), "heating_eplus": e_heat, "heating_bear": b_heat,
                         "cooling_eplus": e_cool, "cooling_bear": b_cool})[keep].reset_index(drop=True)
    month = (pd.Timestamp("2001-01-01") + pd.to_timedelta(hvac["time"], unit="s")).dt.month
    to_kwh = trace.step / J_PER_KWH
    monthly = (hvac.drop(columns="time").groupby(month.to_numpy()).sum() * to_kwh).rename_axis("month")
    # The hourly statistics are of hourly means, whatever the step (a shorter one is averaged per hour).
    hourly = hvac.drop(columns="time").groupby((hvac["time"] // HOUR_S).to_numpy()).mean()
    energy: dict[str, Any] = {}
    for mode in ("heating", "cooling"):
        energy[f"{mode}_eplus_kWh"] = float(hvac[f"{mode}_eplus"].sum() * to_kwh)
        energy[f"{mode}_bear_kWh"] = float(hvac[f"{mode}_bear"].sum() * to_kwh)
        energy[f"{mode}_monthly_nmbe"], energy[f"{mode}_monthly_cvrmse"] = g14(
            monthly[f"{mode}_eplus"].to_numpy(), monthly[f"{mode}_bear"].to_numpy())
        energy[f"{mode}_hourly_nmbe"], energy[f"{mode}_hourly_cvrmse"] = g14(
            hourly[f"{mode}_eplus"].to_numpy(), hourly[f"{mode}_bear"].to_numpy())
    energy["load_hourly_nmbe"], energy["load_hourly_cvrmse"] = g14(
        (hourly["heating_eplus"] + hourly["cooling_eplus"]).to_numpy(),
        (hourly["heating_bear"] + hourly["cooling_bear"]).to_numpy())
    return energy, monthly.reset_index(), hvac


def compare(trace: Trace, building: BuildingSpec, settings: ModelSettings, fmu_path: Path,
            warmup_days: float = 7.0, time_zone: float | None = None, spinup_days: int = 0,
            energy_warmup_days: float = 0.0, start_temperature: float | None = None) -> Comparison:
    """Run the FMU on a trace (its protocol decides the HVAC input) and measure it against EnergyPlus; the FMU
    first runs `spinup_days` repetitions of the period's first day, from `start_temperature` in every zone
    (None: the trace's first zone temperatures). The temperature metrics leave out the first
    `warmup_days`, the energy figures the first `energy_warmup_days` (default none: the whole period)."""
    check_zones(trace.zones, building)
    model = BuildingModel(building, settings, time_zone=time_zone)
    physics = model.settings.physics  # "auto" made concrete
    zones = model.zone_names
    n = len(trace.data)
    skip = round(warmup_days * DAY_S / trace.step)
    if not 0 <= skip < n:
        raise ValueError(f"warm-up of {warmup_days:g} days leaves nothing of a {n * trace.step / DAY_S:g}-day "
                         "period to measure")
    keep = np.arange(n) >= skip
    energy_skip = round(energy_warmup_days * DAY_S / trace.step)
    if not 0 <= energy_skip < n:
        raise ValueError(f"an energy warm-up of {energy_warmup_days:g} days leaves nothing of a "
                         f"{n * trace.step / DAY_S:g}-day period to measure")
    protocol = trace.meta["protocol"]
    notes = []
    energy = monthly = hvac = None
    started = time.perf_counter()  # the harness's own cost: controller, FMU run and metrics (EnergyPlus's apart)
    imposed = (trace.zone_frame("Q_control", zones).to_numpy() if protocol["name"] == "same-control"
               else np.zeros((n, len(zones))))
    inputs = fmu_inputs(trace, zones, physics, imposed, spinup_days)
    held = list(trace.meta.get("held_zones", ()))  # free-float's zones EnergyPlus cannot float, held by both
    if protocol["name"] == "ideal-loads" or held:
        heating, cooling = ((protocol["heating_setpoint"], protocol["cooling_setpoint"]) if not held
                            else tuple(trace.meta["held_setpoints"]))
        run = controlled_run(fmu_path, trace, model, inputs, trace.conditioned, heating, cooling, spinup_days,
                             start_temperature)
        if run is None:
            q = ideal_control(model, trace, inputs, trace.conditioned, heating, cooling, None, spinup_days,
                              start_temperature)
            inputs[zone_variables("Q_hvac", len(zones))] = q
    else:
        run = None
    if held:
        notes.append(f"EnergyPlus cannot float {', '.join(held)} (out of its temperature bounds): held in "
                     f"[{heating:g}, {cooling:g}] C by ideal loads in both simulators, the other zones floating")
    if run is None:
        run = run_fmu(fmu_path, trace, model, inputs, spinup_days, start_temperature)
    if protocol["name"] == "ideal-loads":
        controlled = [zones.index(z) for z in trace.conditioned]
        T = run.T_ends[1:, controlled]
        miss = float(np.max(np.maximum(heating - T, 0.0) + np.maximum(T - cooling, 0.0), initial=0.0))
        notes.append(f"FMU conditioned zones stay within {miss:.2g} K of the [{heating:g}, {cooling:g}] C band")
        energy, monthly, hvac = energy_comparison(trace, run, np.arange(n) >= energy_skip)
        energy["band_miss_K"] = miss
    reference = trace.zone_frame("T", zones)[keep]
    means = run.T_means
    simulated = pd.DataFrame(means[keep], columns=zones, index=reference.index)
    columns = {"time": trace.data["time"].to_numpy()}
    for i, z in enumerate(zones):
        columns[f"T_eplus[{z}]"] = trace.data[f"T[{z}]"].to_numpy()
        columns[f"T_fmu[{z}]"] = means[:, i]
    columns["T_out"] = trace.data["T_out"].to_numpy()
    series = pd.DataFrame(columns)
    # Under ideal loads (and in held zones) the thermostat sets the swing of conditioned zones: only the others float.
    controlled = set(trace.conditioned) if protocol["name"] == "ideal-loads" or held else set()
    floating = [z for z in zones if z not in controlled]
    swing = pd.Series(np.nan, index=zones, name="swing_ratio")
    if floating:
        swing[floating] = swing_ratio(reference[floating], simulated[floating], round(DAY_S / trace.step))
    metrics = temperature_metrics(reference, simulated)
    case = {
        "building": building.name, "weather": trace.meta["weather"]["file"], "protocol": protocol["name"]
        + ("" if protocol.get("internal_gains", True) else "-no-gains"),
        "physics": physics, "period": trace.meta["period"], "step_s": trace.step, "warmup_days": warmup_days,
        "spinup_days": spinup_days, "energy_warmup_days": energy_warmup_days, "start_temperature": start_temperature,
        "zones": len(zones), "bear_seconds": round(time.perf_counter() - started, 2),
        "energyplus_seconds": trace.meta.get("energyplus_seconds"),  # as recorded when EnergyPlus ran the trace
    }
    return Comparison(case, metrics, series[keep].reset_index(drop=True), energy,
                      monthly, hvac, notes, swing)
