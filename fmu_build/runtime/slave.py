"""The slave core of a BEAR building FMU, driven by either runtime's FMI layer.

This module runs only inside an FMU, as <package>.slave next to <package>.model (a copy of
bear_fmu.model) and <package>.layout. The core keeps every value in numpy arrays (index = value
reference, Integers and Booleans after the Reals) that the FMI layer reads and writes in place: the C
layer (fmu_build/native/bear_fmi2.c) through their addresses, pythonfmu's Fmi2Slave (pythonfmu_slave)
by indexing; those arrays are never rebound. The FMI layer checks values and modes; the core's methods
return an FMI status (0 ok, 1 warning, 3 error) and queue messages in `messages` as (status, category, text).

One step from t to t+h is split at the whole hours it crosses (`hour_pieces`), so that the hourly schedules are
piecewise constant over each piece; each piece is the native model's
    x = step.step(a, x, T_out, T_ground, ghi, dni, dhi, q_air=Q_hvac+Q_other, activity=activity,
                  occupants=occupants, internal_gains=scheduled_gains, people=scheduled_occupants, end=...)
(the same as stepping with q = model.node_heat(...) per node) with the master's inputs held over the step, as
FMI means them. The embedded weather ramps linearly over each piece between its values at the piece's ends
(`end`: a first-order hold, exact for the hourly series interpolated linearly), the ground temperature held
per month; so the result does not depend on the communication step through the inputs. The default step
size's discretisation is held; any other costs n exponentials (`BuildingModel.any_stepper`). Under paper and
classic the node heat is Q_hvac+Q_other itself. Under the envelope physics it adds the building's hourly
schedules (lights and equipment, occupants, infiltration, sky loss) of the hour, the solar gains of each
surface and the films' changes (under the embedded weather ramped from the piece's start state to its
predicted end state, `Step.step`; else held at the start state); the occupants inputs are
people beyond the scheduled ones (their heat BEAR's, at the air node), so with the default full_occ = 0 and no
inputs an envelope FMU is the free-floating building. Over the first warmup_days days from the start time the
model reads its schedules, sun and embedded weather at the day after them (`warmup_time`): EnergyPlus's warm-up,
which repeats its period's first day before the period. The states beyond the zone air temperatures (envelope mass nodes) start where they would settle with every
air node held at its T_start and no heat flowing to outdoors or the ground (`BuildingModel.zone_spread`).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import struct
from collections import OrderedDict
from typing import Any

import numpy as np

from .layout import KIND_OUTPUT, Layout, build_layout
from .model import BuildingModel, BuildingSpec, ModelSettings, Step, sensible_heat
from .model.boundary import HourlySeries, hour_pieces, warmup_time

OK, WARNING, ERROR = 0, 1, 3  # FMI statuses
CONFIG_FILE = "config.json"  # written by the builder next to this module
WEATHER_FILE = "weather.npy"  # hourly WEATHER_COLUMNS (degC, W/m2), row 0 at 1 January 00:00
STATE_MAGIC = b"BEARFMU2"
STATE_VERSION = 2
# The head of a state: magic, version, FMI mode (MODES' index), total size, checksum (BLAKE2b, 8 bytes, of all
# that follows the checksum), the FMU's digest (16 bytes), n_x, n_real, n_int, 0, time and start time (s).
STATE_HEAD = struct.Struct("<8sIIQ8s16sIIII2d")
CHECKSUM_END = 32  # the checksum is bytes 24..32 of the head
MODES = ("instantiated", "initialization", "step", "terminated")  # the FMI layers' modes, in this order
MAX_STEPPERS = 64  # step sizes kept per instance, the least recently used dropped (memory stays bounded)
_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


class FmuData:
    """What every instance of this FMU shares: config, layout, weather, start values and models."""

    def __init__(self, package_dir: str):
        with open(os.path.join(package_dir, CONFIG_FILE), encoding="utf-8") as f:
            self.config: dict[str, Any] = json.load(f)
        self.guid: str = self.config["guid"]
        self.digest = bytes.fromhex(self.config["digest"])[:16]
        self.spec = BuildingSpec.from_dict(self.config["spec"])
        self.settings = ModelSettings.from_dict(self.config["settings"])
        # Hourly WEATHER_COLUMNS, linear in between, the ground temperature held per month.
        self.weather = HourlySeries(np.load(os.path.join(package_dir, WEATHER_FILE)),
                                    tuple(self.config["weather"]["ground"]))
        self.layout: Layout = build_layout(self.config)
        lay = self.layout
        reals, ints = lay.reals, lay.integers + lay.booleans
        self.real_starts = np.array([np.nan if v.start is None else v.start for v in reals], dtype=np.float64)
        self.int_starts = np.array([int(v.start) for v in ints], dtype=np.int32)
        self.real_bounds = np.array([[-math.inf if v.min is None else v.min for v in reals],
                                     [math.inf if v.max is None else v.max for v in reals]], dtype=np.float64)
        self.int_bounds = np.array([[0 if v.min is None else v.min for v in ints],
                                    [1 if v.max is None else v.max for v in ints]], dtype=np.int32).ravel()
        # A step that leaves a zone's air beyond the range its start may take is warned about (degC).
        self.t_range = (float(self.real_bounds[0][lay.index["zone[1].T_start"]]),
                        float(self.real_bounds[1][lay.index["zone[1].T_start"]]))
        self.kinds = np.array([v.kind for v in lay.variables], dtype=np.int8)
        self.names = [v.name for v in lay.variables]
        # what a refusal of a variable's value appends to its message (its zone's EnergyPlus name, what to do)
        self.notes = [f" ({v.note})" if v.note else "" for v in lay.variables]
        self.n_integer = len(lay.integers)
        self.n_real = len(reals)
        self._models: dict[tuple[ModelSettings, float], BuildingModel] = {}

    def model(self, settings: ModelSettings, time_zone: float) -> BuildingModel:
        """The building model under these settings, built once per process."""
        key = (settings, time_zone)
        if key not in self._models:
            self._models[key] = BuildingModel(self.spec, settings, time_zone=time_zone)
        return self._models[key]


_DATA: FmuData | None = None  # this package is one FMU's: its data are loaded once per process


def create(guid: str) -> "Slave":
    """A new instance (at fmi2Instantiate); the GUID, if given, must be this FMU's (pythonfmu passes none)."""
    global _DATA
    if _DATA is None:
        _DATA = FmuData(_PACKAGE_DIR)
    if guid and guid != _DATA.guid:
        raise ValueError(f"GUID {guid} given, but this FMU's is {_DATA.guid}")
    return Slave(_DATA)


class Slave:
    """One FMU instance: value arrays shared with the FMI layer, the model state and the stepping."""

    def __init__(self, data: FmuData):
        self.data = data
        lay = data.layout
        self.m = lay.n_zones
        self.n_integer = data.n_integer
        self.names = data.names
        self.notes = data.notes
        self.messages: list[tuple[int, str, str]] = []
        self.reals = data.real_starts.copy()
        self.ints = data.int_starts.copy()
        self.real_bounds = data.real_bounds.copy()  # the heat inputs' bounds narrow to max_power * ac_map
        self.int_bounds = data.int_bounds  # [lows..., highs...] of the ints
        self.kinds = data.kinds
        # what the C layer binds: array addresses and sizes
        self.c_view = (self.reals.ctypes.data, self.ints.ctypes.data, self.real_bounds.ctypes.data,
                       self.int_bounds.ctypes.data, self.kinds.ctypes.data, data.n_real, self.n_integer,
                       len(self.ints) - self.n_integer)
        r, idx = self.reals, lay.index
        self._i = {name: idx[name] for name in ("T_out", "T_ground", "ghi", "dni", "dhi", "activity", "P_hvac",
                                                 "T_mean", "shgc", "shgc_weight", "ground_weight", "max_power",
                                                 "time_zone")}
        self._i_physics = idx["physics"] - data.n_real
        self._i_embedded = idx["use_embedded_weather"] - data.n_real
        self._i_warmup = idx["warmup_days"] - data.n_real
        self._warmup_days = 0
        # FMUs without the envelope physics have no schedules to switch (node_heat ignores the flags then)
        self._i_schedules = [idx[name] - data.n_real if name in idx else None
                             for name in ("scheduled_gains", "scheduled_occupants")]
        self._u = [idx[f"U_{name}"] for name in data.config["u_names"]]
        # Views into the value array, made once: the hot path indexes nothing by name.
        self._occ = r[lay.block("occupants")]
        self._q_hvac = r[lay.block("Q_hvac")]
        self._q_other = r[lay.block("Q_other")]
        self._T = r[lay.block("T")]
        self._q_occ = r[lay.block("Q_occ")]
        self._T_start = r[lay.block("T_start")]
        self._full_occ = r[lay.block("full_occ")]
        self._ac_map = r[lay.block("ac_map")]
        q_block = lay.block("Q_hvac")
        self._q_lo = self.real_bounds[0][q_block]
        self._q_hi = self.real_bounds[1][q_block]
        self._q = np.zeros(self.m)
        self._abs_q = np.zeros(self.m)
        self._inv_m = 1.0 / self.m
        self.start_time = 0.0
        self.state_mode = 0  # the FMI mode of the last state restored (MODES' index)
        self._start_model(data.model(data.settings, float(self.reals[self._i["time_zone"]])))

    def _start_model(self, model: BuildingModel) -> None:
        """Use this model from the start values (T_start) on."""
        self.model = model
        self._steppers: OrderedDict[float, Step] = OrderedDict()
        self._allocate_state(model.n_states)
        self._set_initial_state()
        self.time = self.start_time
        self.started = False

    def _allocate_state(self, n: int) -> None:
        """State vectors of n states; stepped in place (the stepper reads x into its own buffer first), so the view
        of the zones stays valid."""
        self.x = np.empty(n)
        self._x_zones = self.x[: self.m]

    def _set_initial_state(self) -> None:
        """Zone temperatures from T_start; any further states at conduction equilibrium with them."""
        np.dot(self.model.zone_spread(), self._T_start, out=self.x)

    def _error(self, text: str) -> int:
        """Queue an error message and return fmi2Error."""
        self.messages.append((ERROR, "logStatusError", text))
        return ERROR

    def _range_status(self) -> int:
        """fmi2Warning naming the zones whose air left the physical range in the last step, else fmi2OK."""
        lo, hi = self.data.t_range
        beyond = np.flatnonzero((self._T < lo) | (self._T > hi))
        if not beyond.size:
            return OK
        first = self.data.layout.index["zone[1].T"]
        zones = ", ".join(f"zone[{i + 1}].T = {self._T[i]:.4g} degC{self.notes[first + i]}"
                          for i in beyond[:5].tolist())
        self.messages.append((WARNING, "logStatusWarning",
                              f"fmi2DoStep: at t = {self.time:.17g} s {zones} (beyond [{lo:g}, {hi:g}] degC: check "
                              "the occupants and heat inputs)"))
        return WARNING

    # ---------------------------------------------------------------------------------- modes

    def setup_experiment(self, start_time: float) -> int:
        """Record the start time (s since 1 January 00:00); a non-finite one is refused."""
        if not math.isfinite(start_time):
            return self._error(f"fmi2SetupExperiment: start time {start_time!r} s is not a finite number")
        self.start_time = float(start_time)
        self.time = self.start_time
        return OK

    def settings(self) -> ModelSettings:
        """The model settings given by the current parameter values."""
        r, i = self.reals, self._i
        return self.data.settings.with_(
            physics=self.data.config["physics_names"][int(self.ints[self._i_physics]) - 1], u_values=r[self._u] if self._u else None, shgc=float(r[i["shgc"]]),
            shgc_weight=float(r[i["shgc_weight"]]), ground_weight=float(r[i["ground_weight"]]),
            max_power=float(r[i["max_power"]]), full_occ=self._full_occ, ac_map=self._ac_map)

    def _apply_parameters(self) -> int:
        """Build (or fetch) the model of the current parameters and bound the HVAC inputs by max_power."""
        try:
            settings = self.settings()
            model = self.data.model(settings, float(self.reals[self._i["time_zone"]]))
        except ValueError as exc:
            return self._error(f"invalid parameters: {exc}")
        if model is not self.model:
            self.model = model
            self._steppers = OrderedDict()
        np.multiply(self._ac_map, settings.max_power, out=self._q_hi)
        np.negative(self._q_hi, out=self._q_lo)
        self._embedded = bool(self.ints[self._i_embedded])
        self._warmup_days = int(self.ints[self._i_warmup])
        self._scheduled_gains, self._scheduled_people = (True if k is None else bool(self.ints[k])
                                                         for k in self._i_schedules)
        return OK

    def _check_heat_inputs(self) -> int:
        """fmi2Error naming the first zone whose Q_hvac lies beyond max_power * ac_map."""
        bad = np.flatnonzero((self._q_hvac < self._q_lo) | (self._q_hvac > self._q_hi))
        if bad.size:
            i = int(bad[0])
            return self._error(f"zone[{i + 1}].Q_hvac = {self._q_hvac[i]:.17g} W is beyond max_power * ac_map = "
                               f"{self._q_hi[i]:.17g} W{self.notes[self.data.layout.index['zone[1].Q_hvac'] + i]}")
        return OK

    def exit_initialization_mode(self) -> int:
        """Apply the parameters, start from T_start and compute the initial outputs."""
        status = self._apply_parameters()
        if status == OK:
            status = self._check_heat_inputs()
        if status != OK:
            return status
        if len(self.x) != self.model.n_states:
            self._allocate_state(self.model.n_states)
        self._set_initial_state()
        self.time = self.start_time
        self.started = True
        return self.update_outputs()

    def reset(self) -> int:
        """Back to the state after instantiation: start values, build-time model."""
        self.reals[:] = self.data.real_starts
        self.ints[:] = self.data.int_starts
        self.real_bounds[:] = self.data.real_bounds
        self.start_time = 0.0
        self._warmup_days = 0
        self._start_model(self.data.model(self.data.settings, float(self.reals[self._i["time_zone"]])))
        return OK

    # ----------------------------------------------------------------------------------- step

    def _stepper(self, h: float) -> Step:
        """The exact discretisation for a piece of h s, with the ramp: the default step's held, others modal
        (`BuildingModel.any_stepper`); the least recently used dropped beyond MAX_STEPPERS sizes."""
        stepper = self._steppers.get(h)
        if stepper is None:
            if len(self._steppers) >= MAX_STEPPERS:
                self._steppers.popitem(last=False)
            model = self.model
            stepper = self._steppers[h] = model.stepper(h, ramp=True) if h == model.settings.dt else \
                model.any_stepper(h)
        else:
            self._steppers.move_to_end(h)
        return stepper

    def do_step(self, t: float, h: float) -> int:
        """Advance from t to t+h (s) with the inputs held at their values at t and the embedded weather ramped."""
        if not 0.0 < h < math.inf:
            return self._error(f"fmi2DoStep: communication step size {h!r} s must be positive and finite")
        if not abs(t - self.time) <= 1e-9 * max(1.0, abs(self.time)):
            return self._error(f"fmi2DoStep: called at t = {t!r} s, but the FMU is at t = {self.time!r} s "
                               "(set an FMU state to go back)")
        r, i = self.reals, self._i
        np.add(self._q_hvac, self._q_other, out=self._q)
        activity, occ, gains, people = r[i["activity"]], self._occ, self._scheduled_gains, self._scheduled_people
        t_out, t_ground, ghi, dni, dhi = r[i["T_out"]], r[i["T_ground"]], r[i["ghi"]], r[i["dni"]], r[i["dhi"]]
        end = None  # the master's inputs are held over the step
        for a, piece in hour_pieces(t, h):
            a = warmup_time(a, self.start_time, self._warmup_days)
            if self._embedded:
                t_out, ghi, dni, dhi, t_ground = self.data.weather.at(a)
                end = self.data.weather.at(a + piece)[:4]
            self._stepper(piece).step(a, self.x, t_out, t_ground, ghi, dni, dhi, self._q, activity, occ, gains, people,
                                      out=self.x, end=end)
        self.time = t + h
        self.update_outputs()
        return self._range_status()

    def update_outputs(self) -> int:
        """Outputs from the state and the current inputs (also called by the FMI layer after new inputs)."""
        if not self.started:
            self._set_initial_state()
        r, i = self.reals, self._i
        self._T[:] = self._x_zones
        t_mean = float(self._T.sum()) * self._inv_m  # as the stepper takes it (np.mean costs microseconds)
        r[i["T_mean"]] = t_mean
        np.multiply(self._occ, sensible_heat(r[i["activity"]], t_mean), out=self._q_occ)
        # the envelope's scheduled occupants heat the zones beside the inputs' (BEAR's heat, at T_mean)
        k, gains = self._i_schedules[1], self.model.gains
        if gains is not None and (k is None or self.ints[k]):
            self._q_occ += gains.people_heat(warmup_time(self.time, self.start_time, self._warmup_days),
                                             self._x_zones)
        r[i["P_hvac"]] = np.abs(self._q_hvac, out=self._abs_q).sum()
        return OK

    # ------------------------------------------------------------------------------ FMU state

    def get_state(self, mode: int) -> bytes:
        """Everything that makes this instance's future, with the FMI layer's mode, as bytes (raw float64, int32)."""
        self.update_outputs()  # the outputs of the state itself (all finite)
        body = b"".join((self.x.tobytes(), self.reals.tobytes(), self.ints.tobytes()))
        head = STATE_HEAD.pack(STATE_MAGIC, STATE_VERSION, mode, STATE_HEAD.size + len(body), bytes(8),
                               self.data.digest, len(self.x), len(self.reals), len(self.ints), 0, self.time,
                               self.start_time)
        rest = head[CHECKSUM_END:] + body
        return head[:CHECKSUM_END - 8] + _checksum(rest) + rest

    def _check_state(self, state: bytes) -> tuple | str:
        """The state's head fields and arrays if it fits this FMU and holds valid values, else why not."""
        if len(state) < STATE_HEAD.size:
            return f"{len(state)} bytes are no FMU state"
        magic, version, mode, size, checksum, digest, n_x, n_real, n_int, _, time, start = STATE_HEAD.unpack_from(state)
        if magic != STATE_MAGIC or version != STATE_VERSION:
            return f"not an FMU state of the Python runtimes, version {STATE_VERSION}"
        if size != len(state):
            return f"the state has {len(state)} bytes, its head says {size}"
        if _checksum(state[CHECKSUM_END:]) != checksum:
            return "the state is corrupted (its checksum does not match)"
        if digest != self.data.digest or n_real != len(self.reals) or n_int != len(self.ints):
            return "the state was made by another FMU"
        if size != STATE_HEAD.size + 8 * (n_x + n_real) + 4 * n_int:
            return "the state has the wrong size for this FMU"
        if mode >= len(MODES) or not (math.isfinite(time) and math.isfinite(start)):
            return "the state's time or mode is not valid"
        x = np.frombuffer(state, dtype=np.float64, count=n_x, offset=STATE_HEAD.size)
        reals = np.frombuffer(state, dtype=np.float64, count=n_real, offset=STATE_HEAD.size + 8 * n_x)
        ints = np.frombuffer(state, dtype=np.int32, count=n_int, offset=STATE_HEAD.size + 8 * (n_x + n_real))
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            return f"the state holds a non-finite value (state {int(bad[0])})"
        lo, hi = self.data.real_bounds
        bad = np.flatnonzero(~np.isfinite(reals) | ((self.kinds[:n_real] != KIND_OUTPUT) & ((reals < lo) | (reals > hi))))
        if bad.size:
            k = int(bad[0])
            return f"the state's {self.names[k]} = {float(reals[k])!r} is not finite or outside its range{self.notes[k]}"
        n = len(self.ints)
        bad = np.flatnonzero((ints < self.int_bounds[:n]) | (ints > self.int_bounds[n:]))
        if bad.size:
            return f"the state's {self.names[n_real + int(bad[0])]} = {int(ints[int(bad[0])])} is outside its range"
        return mode, time, start, x, reals, ints

    def set_state(self, state: bytes) -> int:
        """Restore a state made by get_state of this FMU (any instance, any process); its mode is then in
        `state_mode`. A state that does not fit or holds invalid values is refused and changes nothing."""
        checked = self._check_state(bytes(state))
        if isinstance(checked, str):
            return self._error(f"fmi2SetFMUstate: {checked}")
        mode, time, start, x, reals, ints = checked
        kept = self.reals.copy(), self.ints.copy()
        self.reals[:], self.ints[:] = reals, ints
        status = self._apply_parameters()
        if status == OK and mode >= MODES.index("step"):
            status = self._check_heat_inputs()
        if status == OK and len(x) != self.model.n_states:
            status = self._error(f"fmi2SetFMUstate: the state has {len(x)} states, its physics {self.model.n_states}")
        if status != OK:
            self.reals[:], self.ints[:] = kept
            self._apply_parameters()
            return status
        if len(x) != len(self.x):
            self._allocate_state(len(x))
        self.x[:] = x
        self.time, self.start_time, self.started, self.state_mode = time, start, mode >= MODES.index("step"), mode
        return self.update_outputs()


def _checksum(data: bytes) -> bytes:
    """8 bytes of BLAKE2b over data."""
    return hashlib.blake2b(data, digest_size=8).digest()
