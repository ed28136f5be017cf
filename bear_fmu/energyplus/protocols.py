"""Comparison protocols: transformations of an EnergyPlus model (epJSON dict) that make it comparable with BEAR.

Every protocol removes the model's HVAC (air loops, zone equipment, thermostats, plant, water heating, sizing),
then adds what it needs:
- `free-float`: nothing; the zones float (optionally with lights and plug loads switched off);
- `ideal-loads`: one ZoneHVAC:IdealLoadsAirSystem per conditioned zone (a zone the model had a thermostat
  for), without limits or outdoor air, held by a thermostat (dual setpoint, or one setpoint if both are equal);
- `same-control`: a given heat flow per zone (W, + heats), imposed as an all-convective OtherEquipment object
  read from a Schedule:File, so that EnergyPlus and BEAR see the same control input.
All protocols also set the run period, the ground temperatures (the same twelve values BEAR gets) and the
output requests. EnergyPlus Management System code that only made sense with the HVAC is removed with it.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
from dataclasses import dataclass, field
from datetime import date, timedelta
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

PROTOCOLS = ("free-float", "ideal-loads", "same-control")
PROTOCOL_LABELS = tuple(p + suffix for p in PROTOCOLS for suffix in ("", "-no-gains"))

YEAR = 2001  # a non-leap year: the TMY calendar (EnergyPlus run periods without a year are 365 days)
DAY_S = 86400.0

# Object types (prefixes) of the HVAC: air and plant loops, zone equipment and its controls, sizing.
HVAC_PREFIXES = (
    "AirConditioner:", "AirLoopHVAC", "AirTerminal:", "AvailabilityManager", "Boiler:", "Branch", "Chiller:",
    "Coil:", "CoilSystem:", "CondenserEquipment", "CondenserLoop", "Connector", "Controller:", "CoolingTower:",
    "Dehumidifier:", "DesignSpecification:", "EvaporativeCooler:", "Fan:", "HeatExchanger:", "HeatPump:",
    "HVACTemplate:", "Humidifier:", "NodeList", "OutdoorAir:", "Pipe:", "PlantEquipment", "PlantLoop", "Pump:",
    "Refrigeration:", "SetpointManager:", "Sizing:", "ThermalStorage:", "ThermostatSetpoint:", "UnitarySystemPerformance:",
    "WaterHeater:", "WaterUse:", "ZoneControl:", "ZoneHVAC:", "ZoneTerminalUnitList",
)
# Output variables of the HVAC side: an EMS sensor reading one has nothing left to read.
_HVAC_VARIABLE_PREFIXES = ("air system ", "system node ", "fan ", "cooling coil ", "heating coil ", "pump ",
                           "unitary system ", "water heater ", "plant ", "zone air terminal ", "baseboard ")
# Actuated component types of the HVAC side: an EMS actuator of one (a node's setpoint, say) drives nothing left.
_HVAC_ACTUATOR_PREFIXES = ("system node ", "fan", "coil", "plant ", "pump", "air terminal", "unitary",
                           "zone temperature control", "outdoor air controller", "ideal loads", "air system",
                           "chiller", "boiler", "zonehvac", "zone hvac")
# Internal gains that the "no internal gains" option switches off (people stay: BEAR models them).
GAIN_TYPES = ("Lights", "ElectricEquipment", "GasEquipment", "HotWaterEquipment", "SteamEquipment",
              "OtherEquipment")
_SIZING_FLAGS = ("do_zone_sizing_calculation", "do_system_sizing_calculation", "do_plant_sizing_calculation",
                 "do_hvac_sizing_simulation_for_sizing_periods")
_MONTHS = ("january", "february", "march", "april", "may", "june", "july", "august", "september", "october",
           "november", "december")
WEEKDAYS = ("Monday", "Tuesday", "Wednesday", "Thursday", "Friday", "Saturday", "Sunday")
# EnergyPlus's own advice when its default (15) is not enough for a free-floating building to settle.
WARMUP_DAYS = 25

PREFIX = "BEAR"  # names of the objects the protocols add
ALWAYS_OFF = f"{PREFIX} ALWAYS OFF"
CONTROL_OBJECT = f"{PREFIX} CONTROL"  # OtherEquipment name prefix (same-control)
IDEAL_OBJECT = f"{PREFIX} IDEAL LOADS"  # ZoneHVAC:IdealLoadsAirSystem name prefix


class ProtocolError(ValueError):
    """A protocol cannot be applied to a model (or is malformed); the message says why."""


@dataclass(frozen=True)
class Period:
    """Whole days of one non-leap year, first and last day included (month, day)."""

    start: tuple[int, int]
    end: tuple[int, int]

    def __post_init__(self) -> None:
        for month, day in (self.start, self.end):
            try:
                date(YEAR, month, day)
            except ValueError:
                raise ProtocolError(f"{month:02d}-{day:02d} is not a day of a non-leap year") from None
        if self.end < self.start:
            raise ProtocolError(f"period {self} ends before it starts; a period lies within one year")

    @classmethod
    def parse(cls, text: str) -> Period:
        """A period from 'MM-DD:MM-DD' (both days included), e.g. '01-01:12-31'."""
        match = re.fullmatch(r"\s*(\d{1,2})-(\d{1,2})\s*:\s*(\d{1,2})-(\d{1,2})\s*", text)
        if match is None:
            raise ProtocolError(f"period must be MM-DD:MM-DD (e.g. 01-01:12-31), got {text!r}")
        m0, d0, m1, d1 = (int(g) for g in match.groups())
        return cls((m0, d0), (m1, d1))

    def __str__(self) -> str:
        return f"{self.start[0]:02d}-{self.start[1]:02d}:{self.end[0]:02d}-{self.end[1]:02d}"

    @property
    def first(self) -> date:
        """The first day."""
        return date(YEAR, *self.start)

    @property
    def n_days(self) -> int:
        """Number of days."""
        return (date(YEAR, *self.end) - self.first).days + 1

    @property
    def start_s(self) -> float:
        """Start in s since 1 January 00:00."""
        return (self.first - date(YEAR, 1, 1)).days * DAY_S

    @property
    def stop_s(self) -> float:
        """End (exclusive: midnight after the last day) in s since 1 January 00:00."""
        return self.start_s + self.n_days * DAY_S

    def days(self) -> list[tuple[int, int]]:
        """Every (month, day) of the period."""
        return [((d := self.first + timedelta(days=k)).month, d.day) for k in range(self.n_days)]

    def n_steps(self, step: float) -> int:
        """Number of steps of `step` seconds."""
        return round(self.n_days * DAY_S / step)


@dataclass(frozen=True, eq=False)
class ControlSchedule:
    """A heat flow per zone (W, + heats the zone) for each step of a period, row k covering [k, k+1) steps.

    data: one column per zone name (EnergyPlus's upper-case names), one row per step; step in s.
    """

    data: pd.DataFrame
    step: float

    def __post_init__(self) -> None:
        values = self.data.to_numpy(dtype=float)
        if values.size == 0 or not np.all(np.isfinite(values)):
            raise ProtocolError("a control schedule needs finite heat flows (W) for every zone and step")
        object.__setattr__(self, "data", self.data.set_axis([str(c).upper() for c in self.data.columns], axis=1))

    @property
    def digest(self) -> str:
        """A sha256 of the schedule's values, names and step (part of a trace's cache key)."""
        h = hashlib.sha256(json.dumps([list(self.data.columns), self.step]).encode())
        h.update(np.ascontiguousarray(self.data.to_numpy(dtype=float)).tobytes())
        return h.hexdigest()

    @classmethod
    def from_csv(cls, path: str | Path, step: float) -> ControlSchedule:
        """A schedule from a CSV with one column per zone (W); a 'time' column, if any, is dropped."""
        frame = pd.read_csv(path)
        return cls(frame.drop(columns=[c for c in ("time", "timestamp") if c in frame.columns]), step)


@dataclass(frozen=True)
class Protocol:
    """What is done to the model: a protocol name, internal gains on or off, and its thermostat or control.

    heating/cooling: the ideal loads' setpoints (degC); equal values give a single-setpoint thermostat.
    control: the per-zone heat flows of `same-control`.
    """

    name: str
    internal_gains: bool = True
    heating: float = 20.0
    cooling: float = 24.0
    control: ControlSchedule | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.name not in PROTOCOLS:
            raise ProtocolError(f"unknown protocol {self.name!r}; valid: {', '.join(PROTOCOLS)}")
        if self.name == "ideal-loads" and not self.heating <= self.cooling:
            raise ProtocolError(f"the heating setpoint {self.heating} C is above the cooling one {self.cooling} C")
        if self.control is not None and self.name != "same-control":
            raise ProtocolError(f"a control schedule goes with the same-control protocol, not {self.name}")

    @property
    def label(self) -> str:
        """A short case label, e.g. 'free-float', 'free-float-no-gains', 'ideal-loads'."""
        return self.name + ("" if self.internal_gains else "-no-gains")

    @classmethod
    def from_label(cls, label: str, heating: float = 20.0, cooling: float = 24.0,
                   control: ControlSchedule | None = None) -> Protocol:
        """A protocol from its label ('free-float', 'ideal-loads-no-gains', ...) and settings."""
        name = label.removesuffix("-no-gains")
        if name not in PROTOCOLS:
            raise ProtocolError(f"unknown protocol {label!r}; valid: {', '.join(PROTOCOL_LABELS)}")
        return cls(name, internal_gains=name == label, heating=heating, cooling=cooling, control=control)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-compatible description (the control schedule by its digest)."""
        out: dict[str, Any] = {"name": self.name, "internal_gains": self.internal_gains}
        if self.name == "ideal-loads":
            out.update(heating_setpoint=self.heating, cooling_setpoint=self.cooling)
        if self.control is not None:
            out["control_sha256"] = self.control.digest
        return out


@dataclass(frozen=True)
class Transformed:
    """A transformed model and what the comparison needs to know about it (zone names upper case)."""

    model: dict[str, Any]
    conditioned: tuple[str, ...]
    removed: dict[str, int]
    control_rows: pd.DataFrame | None = None  # same-control: the Schedule:File's rows, to write at control_csv


def _objects(model: dict[str, Any], kind: str) -> dict[str, dict[str, Any]]:
    """The objects of one type (an empty dict when there are none)."""
    return model.get(kind, {})


def _zone_lists(model: dict[str, Any]) -> dict[str, list[str]]:
    """ZoneList name (upper) -> zone names (upper)."""
    return {name.upper(): [z["zone_name"].upper() for z in obj.get("zones", [])]
            for name, obj in _objects(model, "ZoneList").items()}


def conditioned_zones(model: dict[str, Any]) -> tuple[str, ...]:
    """Zones (upper case, model order) that have a thermostat in the original model."""
    lists = _zone_lists(model)
    controlled: set[str] = set()
    for obj in _objects(model, "ZoneControl:Thermostat").values():
        target = obj["zone_or_zonelist_name"].upper()
        controlled.update(lists.get(target, [target]))
    return tuple(z.upper() for z in _objects(model, "Zone") if z.upper() in controlled)


def _remove_hvac(model: dict[str, Any]) -> dict[str, int]:
    """Delete the HVAC object families and the EMS code that reads or drives them; counts by type."""
    removed: dict[str, int] = {}
    gone: set[str] = set()
    for kind in [k for k in model if k.startswith(HVAC_PREFIXES)]:
        removed[kind] = len(model[kind])
        gone.update(name.upper() for name in model.pop(kind))
    _remove_orphan_ems(model, gone, removed)
    return removed


def _drop(model: dict[str, Any], kind: str, names: set[str], removed: dict[str, int]) -> None:
    """Delete the named objects of one type, counting them."""
    objects = _objects(model, kind)
    for name in [n for n in objects if n.upper() in names]:
        del objects[name]
        removed[kind] = removed.get(kind, 0) + 1
    if kind in model and not model[kind]:
        del model[kind]


def _remove_orphan_ems(model: dict[str, Any], gone: set[str], removed: dict[str, int]) -> None:
    """Delete EMS sensors/actuators/internal variables of removed objects, then the programs that used them."""
    dead: set[str] = set()
    for name, obj in _objects(model, "EnergyManagementSystem:Sensor").items():
        key = str(obj.get("output_variable_or_output_meter_index_key_name", "")).upper()
        variable = str(obj.get("output_variable_or_output_meter_name", "")).lower()
        if key in gone or variable.startswith(_HVAC_VARIABLE_PREFIXES):
            dead.add(name.upper())
    for name, obj in _objects(model, "EnergyManagementSystem:Actuator").items():
        if (str(obj.get("actuated_component_unique_name", "")).upper() in gone
                or str(obj.get("actuated_component_type", "")).lower().startswith(_HVAC_ACTUATOR_PREFIXES)):
            dead.add(name.upper())
    for name, obj in _objects(model, "EnergyManagementSystem:InternalVariable").items():
        if str(obj.get("internal_data_index_key_name", "")).upper() in gone:
            dead.add(name.upper())
    for kind in ("EnergyManagementSystem:Sensor", "EnergyManagementSystem:Actuator",
                 "EnergyManagementSystem:InternalVariable"):
        _drop(model, kind, dead, removed)
    # A program (or subroutine) that touches a deleted name served the HVAC: it goes too, and so on.
    code = ("EnergyManagementSystem:Program", "EnergyManagementSystem:Subroutine")
    while dead:
        words = re.compile(r"\b(" + "|".join(map(re.escape, sorted(dead))) + r")\b", re.IGNORECASE)
        stale = {name.upper() for kind in code for name, obj in _objects(model, kind).items()
                 if words.search(" ".join(line.get("program_line", "") for line in obj.get("lines", [])))}
        if not stale:
            break
        dead |= stale
        for kind in code:
            _drop(model, kind, stale, removed)
    for kind in ("EnergyManagementSystem:OutputVariable", "EnergyManagementSystem:MeteredOutputVariable",
                 "EnergyManagementSystem:TrendVariable"):  # reports of a deleted variable
        _drop(model, kind, {name.upper() for name, obj in _objects(model, kind).items()
                            if str(obj.get("ems_variable_name", "")).upper() in dead}, removed)
    managers = _objects(model, "EnergyManagementSystem:ProgramCallingManager")
    for obj in managers.values():
        obj["programs"] = [p for p in obj.get("programs", []) if p.get("program_name", "").upper() not in dead]
    _drop(model, "EnergyManagementSystem:ProgramCallingManager",
          {name.upper() for name, obj in managers.items() if not obj["programs"]}, removed)


def _constant_schedule(model: dict[str, Any], name: str, value: float) -> str:
    """Add a Schedule:Constant (no type limits) and return its name."""
    model.setdefault("Schedule:Constant", {})[name] = {"hourly_value": value}
    return name


def _gains_off(model: dict[str, Any]) -> None:
    """Switch lights and equipment off by pointing their schedules at a constant zero."""
    off = _constant_schedule(model, ALWAYS_OFF, 0.0)
    for kind in GAIN_TYPES:
        for obj in _objects(model, kind).values():
            obj["schedule_name"] = off


def _add_ideal_loads(model: dict[str, Any], zones: tuple[str, ...], heating: float, cooling: float) -> None:
    """An unlimited ideal loads air system and a thermostat in each zone (names upper case)."""
    names = {z.upper(): z for z in _objects(model, "Zone")}
    # EnergyPlus's thermostat control types: 3 single heating-or-cooling setpoint, 4 dual setpoint.
    if heating == cooling:
        setpoint = _constant_schedule(model, f"{PREFIX} SETPOINT", heating)
        control_type, thermostat_kind = 3.0, "ThermostatSetpoint:SingleHeatingOrCooling"
        model[thermostat_kind] = {f"{PREFIX} SETPOINT": {"setpoint_temperature_schedule_name": setpoint}}
    else:
        heat = _constant_schedule(model, f"{PREFIX} HEATING SETPOINT", heating)
        cool = _constant_schedule(model, f"{PREFIX} COOLING SETPOINT", cooling)
        control_type, thermostat_kind = 4.0, "ThermostatSetpoint:DualSetpoint"
        model[thermostat_kind] = {f"{PREFIX} SETPOINT": {"heating_setpoint_temperature_schedule_name": heat,
                                                         "cooling_setpoint_temperature_schedule_name": cool}}
    control = _constant_schedule(model, f"{PREFIX} THERMOSTAT TYPE", control_type)
    for zone in zones:
        zname = names[zone]
        ideal = f"{IDEAL_OBJECT} {zone}"
        supply = f"{zone} {PREFIX} SUPPLY"
        model.setdefault("ZoneHVAC:IdealLoadsAirSystem", {})[ideal] = {
            "zone_supply_air_node_name": supply,
            "heating_limit": "NoLimit",
            "cooling_limit": "NoLimit",
            "dehumidification_control_type": "None",
            "humidification_control_type": "None",
            "outdoor_air_economizer_type": "NoEconomizer",
            "heat_recovery_type": "None",
        }
        model.setdefault("ZoneHVAC:EquipmentList", {})[f"{zone} {PREFIX} EQUIPMENT"] = {
            "load_distribution_scheme": "SequentialLoad",
            "equipment": [{"zone_equipment_object_type": "ZoneHVAC:IdealLoadsAirSystem",
                           "zone_equipment_name": ideal,
                           "zone_equipment_cooling_sequence": 1,
                           "zone_equipment_heating_or_no_load_sequence": 1}],
        }
        model.setdefault("ZoneHVAC:EquipmentConnections", {})[f"{zone} {PREFIX} CONNECTIONS"] = {
            "zone_name": zname,
            "zone_conditioning_equipment_list_name": f"{zone} {PREFIX} EQUIPMENT",
            "zone_air_inlet_node_or_nodelist_name": supply,
            "zone_air_node_name": f"{zone} {PREFIX} AIR NODE",
            # EnergyPlus stops (InitPurchasedAir) on an ideal loads system in a zone without a return node.
            "zone_return_air_node_or_nodelist_name": f"{zone} {PREFIX} RETURN",
        }
        model.setdefault("ZoneControl:Thermostat", {})[f"{zone} {PREFIX} THERMOSTAT"] = {
            "zone_or_zonelist_name": zname,
            "control_type_schedule_name": control,
            "control_1_object_type": thermostat_kind,
            "control_1_name": f"{PREFIX} SETPOINT",
        }


def control_file_frame(control: ControlSchedule, period: Period,
                       daylight_saving: tuple[int, int] | None = None) -> pd.DataFrame:
    """A year of heat flows (W) at the schedule's step, zero outside the period: the Schedule:File rows.

    Two columns per zone, its heating (Q > 0) and its cooling (-Q for Q < 0): EnergyPlus refuses negative
    equipment schedules, so cooling is a second object with a -1 W design level. On daylight-saving days
    (first, last day of the year) EnergyPlus reads schedules an hour ahead: those rows move an hour later,
    so that the heat lands at its standard-time step (as BEAR and the weather count time).
    """
    per_year = round(365 * DAY_S / control.step)
    first = round(period.start_s / control.step)
    n = period.n_steps(control.step)
    if len(control.data) != n:
        raise ProtocolError(f"the control schedule has {len(control.data)} rows; period {period} at a "
                            f"{control.step:g} s step needs {n}")
    q = np.zeros((per_year, control.data.shape[1]))
    q[first:first + n] = control.data.to_numpy(dtype=float)
    if daylight_saving is not None:
        per_day = round(DAY_S / control.step)
        rows = np.arange(per_year)
        on = (rows // per_day + 1 >= daylight_saving[0]) & (rows // per_day + 1 <= daylight_saving[1])
        shift = round(3600.0 / control.step)
        moved = q.copy()
        src = rows[on & (rows + shift < per_year)]
        moved[src + shift] = q[src]
        q = moved
    columns = {}
    for k, zone in enumerate(control.data.columns):
        columns[f"{zone} heating"] = np.maximum(q[:, k], 0.0)
        columns[f"{zone} cooling"] = np.maximum(-q[:, k], 0.0)
    return pd.DataFrame(columns)


def _add_control(model: dict[str, Any], control: ControlSchedule, csv_path: Path) -> None:
    """Per zone of the schedule, a heating and a cooling OtherEquipment (+1 W / -1 W times a file column)."""
    names = {z.upper(): z for z in _objects(model, "Zone")}
    unknown = sorted(set(control.data.columns) - set(names))
    if unknown:
        raise ProtocolError(f"the control schedule names zones the model does not have: {unknown}; "
                            f"its zones: {sorted(names)}")
    if 3600 % control.step:
        raise ProtocolError(f"a control schedule's step must divide an hour (Schedule:File), got {control.step:g} s")
    column = 0
    for zone in control.data.columns:
        for mode, level in (("HEATING", 1.0), ("COOLING", -1.0)):
            column += 1
            schedule = f"{PREFIX} CONTROL {mode} SCHEDULE {zone}"
            model.setdefault("Schedule:File", {})[schedule] = {
                "file_name": str(csv_path),
                "column_number": column,
                "rows_to_skip_at_top": 1,
                "number_of_hours_of_data": 8760,
                "column_separator": "Comma",
                "interpolate_to_timestep": "No",
                "minutes_per_item": int(control.step / 60),
            }
            model.setdefault("OtherEquipment", {})[f"{CONTROL_OBJECT} {mode} {zone}"] = {
                "zone_or_zonelist_or_space_or_spacelist_name": names[zone],
                "fuel_type": "None",
                "schedule_name": schedule,
                "design_level_calculation_method": "EquipmentLevel",
                "design_level": level,
                "fraction_latent": 0.0,
                "fraction_radiant": 0.0,
                "fraction_lost": 0.0,
            }


def january_first_weekday(model: dict[str, Any]) -> int:
    """The model's weekday of 1 January (0 Monday .. 6 Sunday), from its first run period's start weekday."""
    run = next(iter(_objects(model, "RunPeriod").values()), {})
    weekday = WEEKDAYS.index(str(run.get("day_of_week_for_start_day", "Sunday")).capitalize())
    begin = date(YEAR, int(run.get("begin_month", 1)), int(run.get("begin_day_of_month", 1)))
    return (weekday - (begin - date(YEAR, 1, 1)).days) % 7


def _day_of_year(text: str, jan1: int) -> int:
    """Day of the year (from 1) of an EnergyPlus date: 'M/D', 'Month D', 'D Month', '2nd Sunday in March',
    'Last Sunday in October' (weekdays counted from the model's 1 January weekday)."""
    t = " ".join(text.split()).lower()
    months = list(_MONTHS)
    if m := re.fullmatch(r"(\d+)\s*/\s*(\d+)", t):
        day = date(YEAR, int(m.group(1)), int(m.group(2)))
    elif (m := re.fullmatch(r"([a-z]+) (\d+)", t)) and m.group(1) in months:
        day = date(YEAR, months.index(m.group(1)) + 1, int(m.group(2)))
    elif (m := re.fullmatch(r"(\d+) ([a-z]+)", t)) and m.group(2) in months:
        day = date(YEAR, months.index(m.group(2)) + 1, int(m.group(1)))
    elif (m := re.fullmatch(r"(1st|2nd|3rd|4th|5th|last) ([a-z]+day) in ([a-z]+)", t)) and m.group(3) in months:
        month, weekday = months.index(m.group(3)) + 1, [w.lower() for w in WEEKDAYS].index(m.group(2))
        days = [d for k in range(31) if (d := date(YEAR, month, 1) + timedelta(days=k)).month == month]
        matching = [d for d in days if (jan1 + (d - date(YEAR, 1, 1)).days) % 7 == weekday]
        day = matching[-1] if m.group(1) == "last" else matching[int(m.group(1)[0]) - 1]
    else:
        raise ProtocolError(f"cannot read the EnergyPlus date {text!r}")
    return (day - date(YEAR, 1, 1)).days + 1


def daylight_saving_days(model: dict[str, Any]) -> tuple[int, int] | None:
    """First and last day of the year (from 1, both whole days) on which EnergyPlus's schedules run on
    daylight-saving time, from RunPeriodControl:DaylightSavingTime; None without one."""
    dst = next(iter(_objects(model, "RunPeriodControl:DaylightSavingTime").values()), None)
    if dst is None:
        return None
    jan1 = january_first_weekday(model)
    return _day_of_year(dst["start_date"], jan1), _day_of_year(dst["end_date"], jan1)


def timestep_seconds(model: dict[str, Any]) -> float:
    """The model's zone timestep in s (EnergyPlus's default: 6 per hour)."""
    per_hour = int(next(iter(_objects(model, "Timestep").values()), {}).get("number_of_timesteps_per_hour", 6))
    return 3600.0 / per_hour


def _set_run(model: dict[str, Any], period: Period, step: float) -> None:
    """One run period over `period` (the model's weekday calendar kept), no sizing, a timestep dividing
    `step`, enough warm-up days."""
    runs = _objects(model, "RunPeriod")
    base = dict(next(iter(runs.values()), {}))  # keep the model's calendar rules (holidays, weather flags)
    weekday = (january_first_weekday(model) + int(period.start_s // DAY_S)) % 7
    base.update(begin_month=period.start[0], begin_day_of_month=period.start[1],
                end_month=period.end[0], end_day_of_month=period.end[1],
                day_of_week_for_start_day=WEEKDAYS[weekday])
    base.pop("begin_year", None)
    base.pop("end_year", None)
    model["RunPeriod"] = {f"{PREFIX} PERIOD": base}
    control = dict(next(iter(_objects(model, "SimulationControl").values()), {}))
    control.update({flag: "No" for flag in _SIZING_FLAGS})
    control["run_simulation_for_sizing_periods"] = "No"
    control["run_simulation_for_weather_file_run_periods"] = "Yes"
    model["SimulationControl"] = {"SimulationControl 1": control}
    timestep = timestep_seconds(model)
    if step % timestep != 0:
        raise ProtocolError(f"step {step:g} s is not a whole number of the model's timesteps ({timestep:g} s)")
    for obj in _objects(model, "Building").values():
        obj["maximum_number_of_warmup_days"] = max(int(obj.get("maximum_number_of_warmup_days", 25)), WARMUP_DAYS)


def _set_ground(model: dict[str, Any], ground12: list[float]) -> None:
    """The same twelve monthly ground temperatures (degC) for F-factor floors and plain ground surfaces."""
    values = {f"{m}_ground_temperature": float(v) for m, v in zip(_MONTHS, ground12)}
    model["Site:GroundTemperature:FCfactorMethod"] = {f"{PREFIX} GROUND": dict(values)}
    model["Site:GroundTemperature:BuildingSurface"] = {f"{PREFIX} GROUND": dict(values)}


def _set_outputs(model: dict[str, Any], variables: list[str]) -> None:
    """Every variable for all keys at the zone timestep into eplusout.csv; other outputs dropped."""
    for kind in [k for k in model if k.startswith(("Output:", "OutputControl:Files"))]:
        del model[kind]
    model["Output:Variable"] = {f"{PREFIX} OUTPUT {i}": {"key_value": "*", "variable_name": v,
                                                          "reporting_frequency": "Timestep"}
                                for i, v in enumerate(variables)}
    # EnergyPlus's own CSV writer is far faster to read back than its SQLite output; the rest is not needed.
    files = {f"output_{kind}": "No" for kind in ("eso", "mtr", "sqlite", "tabular", "json", "rdd", "mdd",
                                                  "audit", "bnd", "eio", "shading", "dxf")}
    model["OutputControl:Files"] = {"OutputControl:Files 1": {**files, "output_csv": "Yes"}}


def transform(model: dict[str, Any], protocol: Protocol, period: Period, step: float, ground12: list[float],
              variables: list[str], control_csv: Path | None = None) -> Transformed:
    """A transformed copy of an epJSON model under a protocol (see the module docstring).

    control_csv: where the same-control protocol's Schedule:File is written (next to the model run).
    """
    if len(ground12) != 12:
        raise ProtocolError(f"ground temperatures need 12 monthly values, got {len(ground12)}")
    out = copy.deepcopy(model)
    if not _objects(out, "Zone"):
        raise ProtocolError("the model has no Zone objects")
    conditioned = conditioned_zones(out)
    removed = _remove_hvac(out)
    rows = None
    if not protocol.internal_gains:
        _gains_off(out)
    if protocol.name == "ideal-loads":
        if not conditioned:
            raise ProtocolError("ideal-loads needs conditioned zones, but the model has no zone thermostat")
        _add_ideal_loads(out, conditioned, protocol.heating, protocol.cooling)
    elif protocol.name == "same-control":
        if protocol.control is None or control_csv is None:
            raise ProtocolError("same-control needs a control schedule and a path for its schedule file")
        if protocol.control.step != step:
            raise ProtocolError(f"the control schedule's step {protocol.control.step:g} s differs from the "
                                f"trace step {step:g} s")
        _add_control(out, protocol.control, control_csv)
        rows = control_file_frame(protocol.control, period, daylight_saving_days(out))
    _set_run(out, period, step)
    _set_ground(out, ground12)
    _set_outputs(out, variables)
    return Transformed(out, conditioned, removed, rows)


class EnergyPlusOutputError(ValueError):
    """An EnergyPlus output file this code cannot read; the message names the file and what is wrong."""


def read_output(csv: Path) -> pd.DataFrame:
    """EnergyPlus's timestep values (eplusout.csv) as a table with columns (variable, KEY), indexed by the
    timestep's end in s since 1 January 00:00."""
    raw = pd.read_csv(csv)
    stamp = raw.pop("Date/Time").str.extract(r"(\d+)/(\d+)\s+(\d+):(\d+)").astype(int)
    day = pd.to_datetime(pd.DataFrame({"year": YEAR, "month": stamp[0], "day": stamp[1]}))
    end = (day - pd.Timestamp(YEAR, 1, 1)).dt.days * 86400.0 + stamp[2] * 3600.0 + stamp[3] * 60.0
    columns = []
    for header in raw.columns:
        # "KEY:Variable Name [unit](TimeStep)"; keys may hold ':', variable names do not.
        match = re.fullmatch(r"(.*):([^:]+?) \[[^]]*\]\(\w+\)", header)
        if match is None:
            raise EnergyPlusOutputError(f"{csv.name}: unexpected column {header!r}")
        columns.append((match.group(2), match.group(1).upper()))
    raw.columns = pd.MultiIndex.from_tuples(columns)
    raw.index = end.to_numpy()
    return raw
