"""EnergyPlus reference traces: a model run under a protocol, exported as a tidy CSV plus a JSON sidecar, cached.

One CSV row per step (default 3600 s); `time` is the step's start in s since 1 January 00:00 and every other
value is the mean of EnergyPlus's zone timesteps inside the step. Columns (SI units):

- `time` (s), `timestamp` ("MM-DD HH:MM" of the step's start);
- site: `T_out` dry-bulb (degC), `T_ground` (degC, what the ground surfaces see), `ghi`, `dni`, `dhi` (W/m2;
  ghi = dhi + dni sin(solar altitude), per zone timestep), `activity` (W/person: people's total heat over
  their count, all zones; carried over hours without people);
- per zone Z (EnergyPlus's upper-case name): `T[Z]` mean air temperature (degC); `occupants[Z]` (people);
  `Q_people[Z]` people's sensible heat; `Q_lights[Z]` lights' heat; `Q_equipment[Z]` electric, gas, hot-water,
  steam and other equipment heat (the protocol's own control objects excluded); `Q_solar[Z]` solar transmitted
  by the windows of Z's enclosure; `Q_infiltration[Z]` infiltration sensible heat gain minus loss;
  `Q_heat[Z]`, `Q_cool[Z]` sensible heating and cooling the HVAC delivered (the ideal loads system's under
  `ideal-loads`, EnergyPlus's "Zone Air System" rates otherwise, both >= 0; of all the copies of a zone with a
  multiplier, as EnergyPlus reports them, while the other columns are one copy's); under `same-control`,
  `Q_control[Z]` the imposed heat flow (+ heats); all in W;
- extra variables asked for: `<variable>[<KEY>]` in EnergyPlus's units.

The sidecar (`.json`) records the EnergyPlus version, the model and weather files with sha256s, the protocol,
period, step, ground temperatures and where they came from, zones (conditioned ones, multipliers, initial
temperatures) and the column schema. A free-float run EnergyPlus cannot finish (a zone leaves its temperature
bounds: Hospital's kitchen, OfficeLarge's data centre without their HVAC) is run again with those zones held in
[heating, cooling] by unlimited ideal loads (`runaway_zones`; the sidecar's held_zones), so the rest floats.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
import re
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bear_fmu.cache import atomic_write_text, cache_dir, sha256_file
from bear_fmu.energyplus.runner import EnergyPlusError
from bear_fmu.energyplus.ground import resolve_ground
from bear_fmu.model import BuildingSpec
from bear_fmu.energyplus.protocols import (
    CONTROL_OBJECT,
    _add_ideal_loads,
    IDEAL_OBJECT,
    YEAR,
    Period,
    Protocol,
    ProtocolError,
    _zone_lists,
    read_output,
    timestep_seconds,
    transform,
)

FORMAT = "bear-fmu trace 1"  # bump when the columns or their meaning change: part of the cache key
CACHE_NAMESPACE = "traces"
HELD_RUNS = 20  # free-float runs tried, each holding the zones the one before named out of EnergyPlus's bounds
# EnergyPlus's two reports of a zone beyond its bounds: "Temperature (high) out of bounds (...) for zone=..." and
# "The temperature of ... C for zone=... is very far out of bounds" (the end on the next line).
_OUT_OF_BOUNDS = re.compile(r'(?:out of bounds|The temperature of \S+ C).*?for zone="([^"]+)"')
DEFAULT_ACTIVITY = 120.0  # W/person, BEAR's default, for a period nobody occupies

SITE_COLUMNS = {
    "T_out": ("degC", "outdoor dry-bulb temperature"),
    "T_ground": ("degC", "ground temperature under the building"),
    "ghi": ("W/m2", "global horizontal irradiance, dhi + dni sin(solar altitude)"),
    "dni": ("W/m2", "direct normal irradiance"),
    "dhi": ("W/m2", "diffuse horizontal irradiance"),
    "activity": ("W/person", "people's metabolic heat per person (total heat / occupant count)"),
}
ZONE_COLUMNS = {
    "T": ("degC", "zone mean air temperature"),
    "occupants": ("people", "occupant count"),
    "Q_people": ("W", "people sensible heat"),
    "Q_lights": ("W", "lights heat"),
    "Q_equipment": ("W", "equipment heat (electric, gas, hot water, steam, other)"),
    "Q_solar": ("W", "solar radiation transmitted by the windows"),
    "Q_infiltration": ("W", "infiltration sensible heat gain minus loss"),
    "Q_heat": ("W", "sensible heating delivered by the HVAC (all copies of a multiplied zone)"),
    "Q_cool": ("W", "sensible cooling delivered by the HVAC (positive; all copies of a multiplied zone)"),
    "Q_control": ("W", "imposed heat flow of the same-control protocol (+ heats)"),
}

# EnergyPlus variables -> how they become columns.
_V_T = "Zone Mean Air Temperature"
_V_OUT = "Site Outdoor Air Drybulb Temperature"
_V_GROUND = "Site Ground Temperature"
_V_DNI = "Site Direct Solar Radiation Rate per Area"
_V_DHI = "Site Diffuse Solar Radiation Rate per Area"
_V_ALT = "Site Solar Altitude Angle"
# The site columns EnergyPlus reports as variables (key Environment); ghi from dni, dhi and _V_ALT (`ghi_of`).
SITE_VARIABLES = {"T_out": _V_OUT, "T_ground": _V_GROUND, "dni": _V_DNI, "dhi": _V_DHI}
ALTITUDE_VARIABLE = _V_ALT
_V_COUNT = "Zone People Occupant Count"
_V_PEOPLE = "Zone People Sensible Heating Rate"
_V_PEOPLE_TOTAL = "Zone People Total Heating Rate"
_V_LIGHTS = "Zone Lights Total Heating Rate"
_V_SOLAR = "Enclosure Windows Total Transmitted Solar Radiation Rate"
_V_INF_GAIN = "Zone Infiltration Sensible Heat Gain Energy"
_V_INF_LOSS = "Zone Infiltration Sensible Heat Loss Energy"
_V_AIR_HEAT = "Zone Air System Sensible Heating Rate"
_V_AIR_COOL = "Zone Air System Sensible Cooling Rate"
_V_IDEAL_HEAT = "Zone Ideal Loads Zone Sensible Heating Rate"
_V_IDEAL_COOL = "Zone Ideal Loads Zone Sensible Cooling Rate"
_V_OBJECT_OTHER = "Other Equipment Convective Heating Rate"
# Equipment object type -> its zone-level total heating rate variable.
_EQUIPMENT = {
    "ElectricEquipment": "Zone Electric Equipment Total Heating Rate",
    "GasEquipment": "Zone Gas Equipment Total Heating Rate",
    "HotWaterEquipment": "Zone Hot Water Equipment Total Heating Rate",
    "SteamEquipment": "Zone Steam Equipment Total Heating Rate",
    "OtherEquipment": "Zone Other Equipment Total Heating Rate",
}


class TraceError(ValueError):
    """A trace cannot be made or read: bad input caught before the run, or a run that lacks what it needs."""


class UnknownOutputVariableError(TraceError):
    """An output variable that this EnergyPlus model does not produce."""


class WeatherCoverageError(TraceError):
    """A weather file without data for some days of the period."""


class ZoneMismatchError(TraceError):
    """The EnergyPlus model's zones and the building's (the FMU's) are not the same set of names."""


def check_zones(model_zones: list[str], building: BuildingSpec) -> None:
    """Raise ZoneMismatchError naming the zones only one side has (names compared upper case)."""
    ours = {z.upper() for z in building.zone_names}
    theirs = {z.upper() for z in model_zones}
    if ours != theirs:
        raise ZoneMismatchError(
            f"the EnergyPlus zones and the FMU's ({building.name}) differ: only in EnergyPlus "
            f"{sorted(theirs - ours) or 'none'}, only in the FMU {sorted(ours - theirs) or 'none'}")


@dataclass(frozen=True)
class TraceRequest:
    """What to run: a model (a BEAR building type or an IDF/epJSON path), weather (a name or an EPW path),
    a protocol, a period, a step (s), optional ground temperatures (12 monthly degC, or "weather"; None: the
    model's own, see `bear_fmu.energyplus.ground`) and extra EnergyPlus output variables."""

    model: str | Path
    weather: str | Path
    protocol: Protocol
    period: Period
    step: float = 3600.0
    ground12: tuple[float, ...] | str | None = None
    extra_variables: tuple[str, ...] = ()


@dataclass(eq=False)
class Trace:
    """An exported trace: the table (one row per step, columns as in the module docstring) and its sidecar."""

    data: pd.DataFrame
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def zones(self) -> list[str]:
        """Zone names (EnergyPlus's, upper case) in model order."""
        return list(self.meta["zones"])

    @property
    def conditioned(self) -> list[str]:
        """Zones that had a thermostat in the model."""
        return list(self.meta["conditioned"])

    @property
    def step(self) -> float:
        """Step in s."""
        return float(self.meta["step_s"])

    def zone_frame(self, quantity: str, zones: list[str] | None = None) -> pd.DataFrame:
        """One per-zone quantity (e.g. "T") as a table with a column per zone."""
        names = self.zones if zones is None else zones
        return pd.DataFrame({z: self.data[f"{quantity}[{z}]"].to_numpy() for z in names}, index=self.data["time"])

    def save(self, folder: str | Path, stem: str = "trace") -> tuple[Path, Path]:
        """Write `<stem>.csv` and `<stem>.json` (sidecar last: its presence marks a whole trace)."""
        folder = Path(folder)
        csv, sidecar = folder / f"{stem}.csv", folder / f"{stem}.json"
        atomic_write_text(csv, self.data.to_csv(index=False, float_format="%.6g"))
        atomic_write_text(sidecar, json.dumps(self.meta, indent=1))
        return csv, sidecar

    @classmethod
    def load(cls, csv: str | Path) -> Trace:
        """A trace from its CSV and the sidecar beside it (same name, .json)."""
        csv = Path(csv)
        sidecar = csv.with_suffix(".json")
        if not sidecar.is_file():
            raise TraceError(f"{csv.name}: no sidecar {sidecar.name} beside it")
        meta = json.loads(sidecar.read_text(encoding="utf-8"))
        if meta.get("format") != FORMAT:
            raise TraceError(f"{sidecar.name}: format {meta.get('format')!r}, this code reads {FORMAT!r}")
        return cls(pd.read_csv(csv), meta)


def column_schema(zones: list[str], same_control: bool, extra: dict[str, str]) -> dict[str, dict[str, str]]:
    """Column name -> unit and description, in CSV order."""
    schema = {"time": {"unit": "s", "description": "step start since 1 January 00:00"},
              "timestamp": {"unit": "", "description": "step start, MM-DD HH:MM"}}
    schema.update({k: {"unit": u, "description": d} for k, (u, d) in SITE_COLUMNS.items()})
    for z in zones:
        for k, (u, d) in ZONE_COLUMNS.items():
            if k != "Q_control" or same_control:
                schema[f"{k}[{z}]"] = {"unit": u, "description": d}
    for column, unit in extra.items():
        schema[column] = {"unit": unit, "description": "extra EnergyPlus output variable"}
    return schema


# ---------------------------------------------------------------------------------------------------------
# Inputs: model, weather, ground temperatures

def model_file(model: str | Path) -> tuple[Path, str | None]:
    """The model file of a request and its BEAR building type (None for a user's file)."""
    from bear_fmu.energyplus.prototypes import canonical_name, is_building_type, prototype_path

    if isinstance(model, str) and is_building_type(model):
        return prototype_path(model), canonical_name(model)
    path = Path(model)
    if not path.is_file():
        if isinstance(model, str) and not path.suffix:
            canonical_name(model)  # raises, listing the building types
        raise TraceError(f"model file not found: {path.name}")
    if path.suffix.casefold() not in (".idf", ".epjson"):
        raise TraceError(f"{path.name}: a model is an .idf or .epJSON file")
    return path, None


def epw_days(path: Path) -> set[tuple[int, int]]:
    """The (month, day) pairs an EPW file has data rows for."""
    days = set()
    with open(path, encoding="latin-1") as f:
        for n, line in enumerate(f):
            fields = line.split(",", 3)
            if n >= 8 and len(fields) > 3:  # 8 header lines, then year, month, day, ...
                try:
                    days.add((int(fields[1]), int(fields[2])))
                except ValueError:
                    raise WeatherCoverageError(f"{path.name}: line {n + 1} has no month and day") from None
    return days


def check_weather(path: Path, period: Period) -> None:
    """Raise WeatherCoverageError if the EPW lacks any day of the period."""
    have = epw_days(path)
    missing = [d for d in period.days() if d not in have]
    if missing:
        shown = ", ".join(f"{m:02d}-{d:02d}" for m, d in missing[:5]) + (" ..." if len(missing) > 5 else "")
        raise WeatherCoverageError(f"{path.name} does not cover period {period}: no data for {len(missing)} "
                                   f"day(s): {shown}")


# ---------------------------------------------------------------------------------------------------------
# Output requests and the pre-run check

def requested_variables(model: dict[str, Any], protocol: Protocol, extra: tuple[str, ...]) -> list[str]:
    """The EnergyPlus variables a trace of this model needs (only those its objects can produce) plus extras."""
    variables = [_V_T, _V_OUT, _V_GROUND, _V_DNI, _V_DHI, _V_ALT, _V_SOLAR, _V_AIR_HEAT, _V_AIR_COOL]
    if model.get("People"):
        variables += [_V_COUNT, _V_PEOPLE, _V_PEOPLE_TOTAL]
    if model.get("Lights"):
        variables.append(_V_LIGHTS)
    has_other = bool(model.get("OtherEquipment")) or protocol.name == "same-control"
    variables += [v for kind, v in _EQUIPMENT.items() if model.get(kind) or (kind == "OtherEquipment" and has_other)]
    if any(k.startswith("ZoneInfiltration:") for k in model):
        variables += [_V_INF_GAIN, _V_INF_LOSS]
    if protocol.name == "ideal-loads":
        variables += [_V_IDEAL_HEAT, _V_IDEAL_COOL]
    if protocol.name == "same-control":
        variables.append(_V_OBJECT_OTHER)
    return variables + [v for v in extra if v not in variables]


def _rdd_names(rdd: Path) -> set[str]:
    """Variable names (lower case) listed in an eplusout.rdd (IDF format)."""
    names = set()
    for line in rdd.read_text(errors="replace").splitlines():
        match = re.match(r"\s*Output:Variable,\s*\*,\s*([^,]+),", line)
        if match:
            names.add(match.group(1).strip().lower())
    return names


def check_variables(model: dict[str, Any], weather: Path, variables: list[str], work: Path) -> None:
    """Run the transformed model for one day (one warm-up day) and raise if any variable is not produced."""
    from bear_fmu.energyplus.runner import run_energyplus, save_epjson

    probe = json.loads(json.dumps(model))
    start = next(iter(probe["RunPeriod"].values()))
    start.update(end_month=start["begin_month"], end_day_of_month=start["begin_day_of_month"])
    for obj in probe.get("Building", {}).values():
        obj.update(minimum_number_of_warmup_days=1, maximum_number_of_warmup_days=1)
    probe["Output:VariableDictionary"] = {"Output:VariableDictionary 1": {"key_field": "IDF"}}
    next(iter(probe["OutputControl:Files"].values()))["output_rdd"] = "Yes"
    path = save_epjson(probe, work / "probe" / "probe.epJSON")
    run_energyplus(path, weather, path.parent, progress=False)
    available = _rdd_names(path.parent / "eplusout.rdd")
    unknown = [v for v in variables if v.lower() not in available]
    if unknown:
        hints = []
        for v in unknown:
            close = difflib.get_close_matches(v.lower(), sorted(available), n=3, cutoff=0.6)
            hints.append(f"{v!r}" + (f" (did you mean: {', '.join(close)}?)" if close else ""))
        raise UnknownOutputVariableError("EnergyPlus does not produce these output variables for this model: "
                                         + "; ".join(hints))


# ---------------------------------------------------------------------------------------------------------
# Reading the run

def zone_multipliers(model: dict[str, Any]) -> dict[str, float]:
    """Each zone's multiplier (upper-case name): its own times that of any ZoneGroup holding it."""
    out = {name.upper(): float(obj.get("multiplier", 1)) for name, obj in model.get("Zone", {}).items()}
    lists = _zone_lists(model)
    for group in model.get("ZoneGroup", {}).values():
        for zone in lists.get(group["zone_list_name"].upper(), []):
            out[zone] *= float(group.get("zone_list_multiplier", 1))
    return out


def _zone_sum(table: pd.DataFrame, variable: str, zones: list[str]) -> pd.DataFrame:
    """A zone variable as (timesteps, zones), zeros for zones that do not report it."""
    out = pd.DataFrame(0.0, index=table.index, columns=zones)
    if variable in table.columns.get_level_values(0):
        block = table[variable]
        for z in zones:
            if z in block.columns:
                out[z] = block[z].fillna(0.0).to_numpy()
    return out


def _keyed(table: pd.DataFrame, variable: str, prefix: str, zones: list[str]) -> pd.DataFrame:
    """An object variable of the protocol's objects named '<prefix> <ZONE>' as (timesteps, zones)."""
    out = pd.DataFrame(0.0, index=table.index, columns=zones)
    if variable in table.columns.get_level_values(0):
        block = table[variable]
        for key in block.columns:
            for z in zones:
                if key == f"{prefix} {z}":
                    out[z] += block[key].fillna(0.0).to_numpy()
    return out


def _site(table: pd.DataFrame, variable: str) -> pd.Series:
    """A site variable (key Environment)."""
    try:
        return table[variable].iloc[:, 0]
    except KeyError:
        raise TraceError(f"the EnergyPlus output lacks the site variable {variable!r}") from None


def ghi_of(dni, dhi, altitude):
    """Global horizontal irradiance (W/m2) from EnergyPlus's direct normal and diffuse horizontal light (W/m2) and
    the sun's altitude (degrees; below the horizon, none): dhi + dni sin(altitude)."""
    return dhi + dni * np.sin(np.radians(np.clip(altitude, 0.0, None)))


def timestep_columns(table: pd.DataFrame, zones: list[str], protocol: Protocol, timestep: float,
                     extra: tuple[str, ...]) -> tuple[pd.DataFrame, dict[str, str]]:
    """The trace's columns at EnergyPlus's timestep (index: timestep end), and extra columns' units."""
    missing = [z for z in zones if (_V_T, z) not in table.columns]
    if missing:
        raise TraceError(f"the EnergyPlus output has no {_V_T!r} for zones {missing}")
    dni, dhi = _site(table, _V_DNI), _site(table, _V_DHI)
    cols: dict[str, Any] = {
        "T_out": _site(table, _V_OUT), "T_ground": _site(table, _V_GROUND),
        "ghi": ghi_of(dni, dhi, _site(table, _V_ALT)), "dni": dni, "dhi": dhi,
    }
    count = _zone_sum(table, _V_COUNT, zones)
    total = _zone_sum(table, _V_PEOPLE_TOTAL, zones).sum(axis=1)
    people = count.sum(axis=1)
    cols["activity"] = (total / people.where(people > 0)).ffill().bfill().fillna(DEFAULT_ACTIVITY)
    control = (_keyed(table, _V_OBJECT_OTHER, f"{CONTROL_OBJECT} HEATING", zones)
               + _keyed(table, _V_OBJECT_OTHER, f"{CONTROL_OBJECT} COOLING", zones))
    equipment = sum(_zone_sum(table, v, zones) for v in _EQUIPMENT.values()) - control
    if protocol.name == "ideal-loads":
        heat = _keyed(table, _V_IDEAL_HEAT, IDEAL_OBJECT, zones)
        cool = _keyed(table, _V_IDEAL_COOL, IDEAL_OBJECT, zones)
    else:
        heat, cool = _zone_sum(table, _V_AIR_HEAT, zones), _zone_sum(table, _V_AIR_COOL, zones)
    infiltration = (_zone_sum(table, _V_INF_GAIN, zones) - _zone_sum(table, _V_INF_LOSS, zones)) / timestep
    per_zone = {
        "T": table[_V_T][zones], "occupants": count, "Q_people": _zone_sum(table, _V_PEOPLE, zones),
        "Q_lights": _zone_sum(table, _V_LIGHTS, zones), "Q_equipment": equipment,
        "Q_solar": _zone_sum(table, _V_SOLAR, zones), "Q_infiltration": infiltration,
        "Q_heat": heat, "Q_cool": cool,
    }
    if protocol.name == "same-control":
        per_zone["Q_control"] = control
    for z in zones:
        for k, frame in per_zone.items():
            cols[f"{k}[{z}]"] = frame[z]
    units: dict[str, str] = {}
    for v in extra:
        if v not in table.columns.get_level_values(0):
            raise UnknownOutputVariableError(f"EnergyPlus reported no values of {v!r}")
        for key in table[v].columns:
            cols[f"{v}[{key}]"] = table[v][key]
            units[f"{v}[{key}]"] = ""
    return pd.DataFrame(cols, index=table.index), units


def to_steps(ts: pd.DataFrame, timestep: float, step: float, period: Period) -> pd.DataFrame:
    """Means of the timestep values within each step; `time` and `timestamp` of the step's start."""
    start = ts.index.to_numpy() - timestep
    k = np.floor((start - period.start_s) / step + 1e-9).astype(int)
    n = period.n_steps(step)
    if k.min() != 0 or k.max() != n - 1 or len(ts) != n * round(step / timestep):
        raise TraceError(f"the EnergyPlus output does not cover period {period} in whole {step:g} s steps "
                         f"({len(ts)} timesteps of {timestep:g} s)")
    means = ts.groupby(k).mean()
    t = np.rint(period.start_s + np.arange(n) * step).astype(np.int64)  # whole seconds: steps divide a day
    stamps = (pd.Timestamp(YEAR, 1, 1) + pd.to_timedelta(t, unit="s")).strftime("%m-%d %H:%M")
    return pd.concat([pd.DataFrame({"time": t, "timestamp": stamps}), means.reset_index(drop=True)], axis=1)


# ---------------------------------------------------------------------------------------------------------
# Making traces

def _key(request: TraceRequest, model_sha: str, weather_sha: str, ground12: list[float], version: str) -> str:
    """The cache key of a request: a digest of everything the trace depends on."""
    text = json.dumps({"format": FORMAT, "energyplus": version, "model": model_sha, "weather": weather_sha,
                       "protocol": request.protocol.to_dict(), "period": str(request.period),
                       "step": request.step, "ground": ground12, "extra": list(request.extra_variables)},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def prepare(request: TraceRequest, work: Path, expect_zones: BuildingSpec | None = None,
            held: tuple[str, ...] = ()) -> tuple[dict[str, Any], dict[str, Any]]:
    """Check a request and transform its model: (transformed epJSON, sidecar facts). Fails fast, runs nothing long.

    expect_zones: the building the trace is for; its zones must be the model's. held: free-float's zones that
    EnergyPlus cannot float (`runaway_zones`), held in [heating, cooling] by unlimited ideal loads.
    """
    from bear_fmu.weather import resolve_weather

    path, building = model_file(request.model)
    weather = resolve_weather(request.weather).path
    check_weather(weather, request.period)
    if not (math.isfinite(request.step) and request.step > 0 and 86400 % request.step == 0):
        raise TraceError(f"step must divide a day into whole steps, got {request.step:g} s")
    ground12, ground_source = resolve_ground(request.model, weather, request.ground12)
    from bear_fmu.energyplus.runner import load_model

    model = load_model(path, work)
    if expect_zones is not None:
        check_zones(list(model.get("Zone", {})), expect_zones)
    variables = requested_variables(model, request.protocol, request.extra_variables)
    try:
        result = transform(model, request.protocol, request.period, request.step, ground12, variables,
                           control_csv=(work / "run" / "control.csv").resolve())
    except ProtocolError as exc:
        raise TraceError(f"{path.name}: {exc}") from None
    if held:
        _add_ideal_loads(result.model, held, request.protocol.heating, request.protocol.cooling)
    facts = {
        "model": {"file": path.name, "sha256": sha256_file(path), "building": building},
        "weather": {"file": weather.name, "sha256": sha256_file(weather)},
        "ground_temperatures": ground12, "ground_source": ground_source,
        "conditioned": list(held or result.conditioned), "removed_objects": result.removed,
        "variables": variables, "zones": [z.upper() for z in model["Zone"]],
        "multipliers": zone_multipliers(model),
        "energyplus_timestep_s": timestep_seconds(result.model), "weather_path": weather,
        "control_rows": result.control_rows,
    }
    return result.model, facts


def run_trace(request: TraceRequest, *, keep: str | Path | None = None, progress: bool = False,
              expect_zones: BuildingSpec | None = None) -> Trace:
    """Run EnergyPlus on a request and export its trace (no cache); `keep`: folder to keep the run in;
    expect_zones: the building whose zones the model must have (checked before running)."""
    from bear_fmu.energyplus.runner import energyplus_version

    with tempfile.TemporaryDirectory(prefix="bear-fmu-trace-") as tmp:
        work = Path(keep) if keep is not None else Path(tmp)
        held: tuple[str, ...] = ()
        for attempt in range(HELD_RUNS):
            try:
                facts, run_dir, seconds = _run(request, work / f"attempt-{attempt}", expect_zones, held, progress)
                break
            except EnergyPlusError as error:
                more = runaway_zones(error) - set(held)
                if request.protocol.name != "free-float" or not more:
                    raise
                if attempt == HELD_RUNS - 1:
                    raise EnergyPlusError(f"EnergyPlus cannot float this model even with {len(held)} zones held by "
                                          f"ideal loads ({', '.join(held)}) in {HELD_RUNS} runs; the last: {error}",
                                          model=error.model, returncode=error.returncode,
                                          err_lines=error.err_lines, err_path=error.err_path) from error
                held = tuple(sorted(set(held) | more))
        table = read_output(run_dir / "eplusout.csv")
    zones = facts["zones"]
    timestep = facts["energyplus_timestep_s"]
    ts, extra_units = timestep_columns(table, zones, request.protocol, timestep, request.extra_variables)
    data = to_steps(ts, timestep, request.step, request.period)
    first = ts.iloc[0]
    meta = {
        "format": FORMAT,
        "energyplus_version": energyplus_version(),
        **{k: facts[k] for k in ("model", "weather", "ground_temperatures", "ground_source")},
        "protocol": request.protocol.to_dict(),
        "period": str(request.period),
        "step_s": request.step,
        "energyplus_timestep_s": timestep,
        "zones": zones,
        "conditioned": facts["conditioned"],
        "multipliers": facts["multipliers"],
        # The first timestep's value: EnergyPlus reports no state at the very start of the period.
        "initial_temperatures": {z: float(first[f"T[{z}]"]) for z in zones},
        "removed_objects": facts["removed_objects"],
        # Free-float's zones EnergyPlus cannot float, held in [heating, cooling] by ideal loads (both simulators).
        "held_zones": list(held), "held_setpoints": [request.protocol.heating, request.protocol.cooling],
        "energyplus_seconds": round(seconds, 2),
        "columns": column_schema(zones, request.protocol.name == "same-control", extra_units),
    }
    return Trace(data[list(meta["columns"])], meta)


def _run(request: TraceRequest, work: Path, expect_zones: BuildingSpec | None, held: tuple[str, ...],
         progress: bool, warmup_only: bool = False) -> tuple[dict[str, Any], Path, float]:
    """One EnergyPlus run of a request in `work`: (facts, run folder, s). Its variables are probed first, unless
    `warmup_only`: then the run writes its eio, for the warm-up days, and nothing is probed."""
    from bear_fmu.energyplus.runner import run_energyplus, save_epjson

    model, facts = prepare(request, work, expect_zones, held)
    weather = facts.pop("weather_path")
    run_dir = work / "run"
    rows = facts.pop("control_rows")
    if rows is not None:  # the probe run reads it too
        atomic_write_text(run_dir / "control.csv", rows.to_csv(index=False, float_format="%.6f"))
    if warmup_only:
        model["OutputControl:Files"]["OutputControl:Files 1"]["output_eio"] = "Yes"
    else:
        check_variables(model, weather, facts["variables"], work)
    path = save_epjson(model, run_dir / f"{Path(facts['model']['file']).stem}.epJSON")
    t0 = time.perf_counter()
    run_energyplus(path, weather, run_dir, progress=progress)
    return facts, run_dir, time.perf_counter() - t0


def runaway_zones(error: EnergyPlusError) -> set[str]:
    """The zones a failed EnergyPlus run names out of its temperature bounds (upper case): a kitchen or a data
    centre without its HVAC."""
    return {zone.upper() for line in error.err_lines for zone in _OUT_OF_BOUNDS.findall(line)}


def trace_dir(request: TraceRequest) -> Path:
    """The cache folder of a request's trace (does not run anything long: hashes files)."""
    from bear_fmu.energyplus.runner import energyplus_version
    from bear_fmu.weather import resolve_weather

    path, _ = model_file(request.model)
    weather = resolve_weather(request.weather).path
    check_weather(weather, request.period)  # before reading the file as a whole year, for a clearer message
    ground12, _ = resolve_ground(request.model, weather, request.ground12)
    key = _key(request, sha256_file(path), sha256_file(weather), ground12, energyplus_version())
    return cache_dir() / CACHE_NAMESPACE / key


WARMUP_FILE = "warmup.json"  # beside a cached trace: EnergyPlus's warm-up days of its run
_WARMUP_RECORD = re.compile(r"^\s*Environment:WarmupDays,\s*(\d+)", re.M)


def energyplus_warmup_days(request: TraceRequest, *, cache: bool = True, progress: bool = False,
                           held: tuple[str, ...] = ()) -> int:
    """How many days EnergyPlus's warm-up repeated the first day of a request's period before it (its eio's
    Environment:WarmupDays): from a run of the period's first day alone, which warms up as the whole period's
    run does (held: its trace's held zones); cached beside the request's trace."""
    record = trace_dir(request) / WARMUP_FILE
    if cache:
        try:
            stored = json.loads(record.read_text())
            if sorted(stored.get("held", [])) == sorted(held):  # a count of the same zones held
                return int(stored["warmup_days"])
        except (FileNotFoundError, ValueError, KeyError, TypeError):
            pass
    first = dataclasses.replace(request, period=Period(request.period.start, request.period.start))
    with tempfile.TemporaryDirectory(prefix="bear-fmu-warmup-") as tmp:
        facts, run_dir, _ = _run(first, Path(tmp), None, tuple(held), progress, warmup_only=True)
        found = _WARMUP_RECORD.findall((run_dir / "eplusout.eio").read_text(errors="replace"))
    if not found:
        raise TraceError(f"{facts['model']['file']}: EnergyPlus's eio reports no warm-up days")
    days = int(found[-1])  # the run period's (design days, if any, come first)
    if cache:
        atomic_write_text(record, json.dumps({"warmup_days": days, "held": sorted(held)}))
    return days


def get_trace(request: TraceRequest, *, cache: bool = True, progress: bool = False,
              expect_zones: BuildingSpec | None = None) -> Trace:
    """The trace of a request from the cache, or run and cached (CSV + sidecar in the cache's traces folder).

    expect_zones: the building whose zones the trace must have (checked before any run, and on cached traces).
    """
    if not cache:
        return run_trace(request, progress=progress, expect_zones=expect_zones)
    folder = trace_dir(request)
    csv = folder / "trace.csv"
    if csv.is_file() and csv.with_suffix(".json").is_file():
        try:
            trace = Trace.load(csv)
        except (TraceError, ValueError, KeyError):
            pass  # an entry an older version wrote, or a damaged one: make it again
        else:
            if expect_zones is not None:
                check_zones(trace.zones, expect_zones)
            return trace
    csv, _ = run_trace(request, progress=progress, expect_zones=expect_zones).save(folder)
    return Trace.load(csv)  # as every later call will see it (the CSV keeps 6 significant digits)
