"""Running BEAR building FMUs from Python with FMPy: a whole period (`simulate`; `simulate_steps` for a table with a row
every step, without FMPy's loop) or step by step (`FmuStepper`).

Times are seconds since 1 January 00:00 (the FMU's embedded weather uses the same clock). Inputs are held
over each communication step at their value at the step start. Both work with every FMU runtime (see
fmu_build.builder), which answer bad input at the call that gives it: the native and c runtimes with fmi2Error
(FmuError status 3; the instance goes on), the pythonfmu runtime with fmi2Fatal (status 4: its library cannot
answer fmi2Error; the instance is lost and, as FMI 2.0 requires, never called again, not even freed). The FMU
is instantiated with logging on, since pythonfmu's library passes no message to the host otherwise. The FMU is
extracted into a temporary folder that goes when the run ends, the stepper is closed or garbage-collected, or
its initialisation fails.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
import weakref
from collections.abc import Callable, Mapping, Sequence
from ctypes import byref, c_size_t, c_void_p
from typing import Any

import numpy as np
import pandas as pd
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.logging import addLoggerProxy
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2FMUstate, fmi2Real,
                       fmi2ValueReference)

WEATHER_INPUTS = ("T_out", "T_ground", "ghi", "dni", "dhi")
FMI2_DISCARD, FMI2_FATAL = 2, 4
TEMP_PREFIX = "bear-fmu-"  # the temporary folders of extracted FMUs (and of builds)
MAX_MESSAGES = 100  # a stepper's log messages kept for its next FmuError
STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


class FmuError(RuntimeError):
    """An FMI call answered with fmi2Discard or worse; `status` is that status, the message the FMU's log."""

    def __init__(self, function: str, status: int, messages: Sequence[str]):
        self.status = status
        detail = "; ".join(messages) or "no message"
        super().__init__(f"{function} returned fmi2{STATUS_NAMES[status]}: {detail}")


def _enumeration_value(variable: Any, value: Any) -> Any:
    """An Enumeration's item name (e.g. physics "classic") as its integer value; other values as given."""
    if isinstance(value, str) and variable.declaredType is not None and variable.declaredType.items:
        items = {item.name: int(item.value) for item in variable.declaredType.items}
        if value not in items:
            raise ValueError(f"{variable.name} must be one of {list(items)}, got {value!r}")
        return items[value]
    return value


def simulate(fmu_path: str | os.PathLike[str], inputs: pd.DataFrame | None = None, start: float = 0.0,
             stop: float | None = None, step: float | None = None,
             start_values: Mapping[str, Any] | None = None, outputs: Sequence[str] | None = None) -> pd.DataFrame:
    """Simulate an FMU from start to stop (s) with communication step = output interval `step` (s).

    inputs: a DataFrame indexed by time (s), one column per input variable; between rows FMPy interpolates
    linearly, so give a row at every step time for piecewise-constant inputs. Weather columns switch the
    embedded weather off unless start_values sets use_embedded_weather. stop and step default to the FMU's
    DefaultExperiment. Returns the outputs (all, or `outputs`) indexed by time (s), start and stop included.
    A failed FMI call raises FmuError with the FMU's messages, a discarded step too (FMPy would end the run
    there and return the rows so far).
    """
    md = read_model_description(str(fmu_path))
    stop = float(md.defaultExperiment.stopTime) if stop is None else float(stop)
    step = float(md.defaultExperiment.stepSize) if step is None else float(step)
    variables = {v.name: v for v in md.modelVariables}
    values = {name: _enumeration_value(variables[name], value) if name in variables else value
              for name, value in (start_values or {}).items()}
    signals = None
    if inputs is not None:
        if any(c in WEATHER_INPUTS for c in inputs.columns):
            values.setdefault("use_embedded_weather", False)
        columns = [("time", np.float64)] + [(str(c), np.float64) for c in inputs.columns]
        signals = np.empty(len(inputs), dtype=columns)
        signals["time"] = inputs.index.to_numpy(dtype=float)
        for c in inputs.columns:
            signals[str(c)] = inputs[c].to_numpy(dtype=float)
    messages: list[str] = []

    def log(env: Any, instance: bytes, status: int, category: bytes, message: bytes) -> None:
        """The FMU's logger callback: keep the message for an FmuError."""
        messages.append(message.decode("utf-8", "replace"))

    # extracted here rather than by FMPy, whose folder stays behind when a call fails
    with tempfile.TemporaryDirectory(prefix=TEMP_PREFIX) as folder:
        try:
            result = simulate_fmu(extract(str(fmu_path), unzipdir=folder), model_description=md, start_time=start,
                                  stop_time=stop, step_size=step, output_interval=step, input=signals,
                                  start_values=values, output=None if outputs is None else list(outputs),
                                  fmi_type="CoSimulation", logger=log, debug_logging=True)
        except FMICallException as exc:
            raise FmuError(exc.function, exc.status, messages) from None
    if not np.isclose(result["time"][-1], stop, rtol=1e-12, atol=1e-9):
        raise FmuError("fmi2DoStep", FMI2_DISCARD, messages)
    frame = pd.DataFrame({name: result[name] for name in result.dtype.names[1:]}, index=result["time"])
    frame.index.name = "time"
    return frame


def simulate_steps(fmu_path: str | os.PathLike[str], inputs: pd.DataFrame, step: float,
                   start_values: Mapping[str, Any] | None = None, outputs: Sequence[str] = (),
                   control: Callable[[int, FmuStepper], np.ndarray] | None = None,
                   controlled: Sequence[str] = ()) -> np.ndarray:
    """Step an FMU through an input table (indexed by time, s, a row every `step` s from the start), each row held
    over its step: the outputs at the start and at every step's end, (rows + 1, outputs). With `control`, the
    columns `controlled` names take control(k, stepper)'s values at step k instead (a controller in the loop,
    reading the FMU before the step).

    The run `simulate` makes of such a table, without FMPy's per-step interpolation and wrappers (`FmuStepper`'s
    raw calls); the columns constant over the table are set once, at initialisation.
    """
    time = inputs.index.to_numpy(dtype=float)
    if len(time) > 1 and not np.allclose(np.diff(time), step, rtol=0.0, atol=1e-9 * step):
        raise ValueError(f"simulate_steps needs a row every {step:g} s")
    names = [str(c) for c in inputs.columns]
    unknown = sorted(set(controlled) - set(names))
    if unknown:
        raise ValueError(f"controlled inputs {unknown} are no columns of the input table; its columns: {names[:8]}...")
    values = inputs.to_numpy(dtype=float)
    constant = (values == values[:1]).all(axis=0) & ~np.isin(names, list(controlled))
    start = {name: float(values[0, j]) for j, name in enumerate(names) if constant[j]}
    start.update(start_values or {})
    if any(name in WEATHER_INPUTS for name in names):
        start.setdefault("use_embedded_weather", False)
    varying = np.ascontiguousarray(values[:, ~constant])
    result = np.empty((len(values) + 1, len(outputs)))
    with FmuStepper(fmu_path, [n for n, c in zip(names, constant) if not c], outputs, start_values=start,
                    start_time=float(time[0]), input_values=varying[0] if len(varying) else None) as fmu:
        result[0] = fmu.get_outputs()
        at = [fmu.input_names.index(name) for name in controlled]
        for k in range(len(varying)):
            fmu.inputs[:] = varying[k]
            if control is not None:
                fmu.inputs[at] = control(k, fmu)
            result[k + 1] = fmu.step(step)
    return result


class _Held:
    """What a stepper owns outside Python's memory: the FMPy instance, its logger and the extracted folder.

    Kept apart from the stepper (and its logger closed over a list, not the stepper) so that a stepper nobody
    closed is still garbage-collected, and this released then.
    """

    def __init__(self) -> None:
        self.messages: list[str] = []
        self.folder = tempfile.mkdtemp(prefix=TEMP_PREFIX)
        self.fmu: FMU2Slave | None = None
        self.lost = False  # answered fmi2Fatal: FMI 2.0 allows no further call on the instance
        messages = self.messages

        def log(env: Any, instance: bytes, status: int, category: bytes, message: bytes) -> None:
            """Keep the message for the next FmuError (the last MAX_MESSAGES: a step's warnings raise nothing)."""
            messages.append(message.decode("utf-8", "replace"))
            del messages[:-MAX_MESSAGES]

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(log)
        addLoggerProxy(byref(self.callbacks))  # formats the FMU's printf-style messages

    def release(self) -> None:
        """Terminate and free the instance (unless it is lost), then remove the folder."""
        fmu, self.fmu = self.fmu, None
        if fmu is not None and not self.lost:
            try:
                fmu.fmi2Terminate(fmu.component)
            except FMICallException:  # an instance not initialised refuses to terminate; it is freed all the same
                pass
            fmu.freeInstance()
        shutil.rmtree(self.folder, ignore_errors=True)


class FmuStepper:
    """A BEAR FMU stepped from Python with preallocated ctypes arrays (the fast path for environments).

    `inputs` and `outputs` name the Real variables exchanged at every step; `self.inputs` is a numpy view of
    the input buffer (write into it, or pass values to `step`), `step` returns a numpy view of the outputs
    (valid until the next step). A call answered with fmi2Discard or worse raises FmuError with the FMU's
    messages (see the module for what each runtime answers).
    """

    def __init__(self, fmu_path: str | os.PathLike[str], inputs: Sequence[str] = (), outputs: Sequence[str] = (),
                 instance_name: str = "bear", start_values: Mapping[str, Any] | None = None, start_time: float = 0.0,
                 input_values: Sequence[float] | np.ndarray | None = None):
        self.model_description = md = read_model_description(str(fmu_path))
        self.variables = {v.name: v for v in md.modelVariables}
        self._held = held = _Held()
        self._release = weakref.finalize(self, held.release)
        self._messages = held.messages
        self._fmu: FMU2Slave | None = None
        self._state_buffer = ctypes.create_string_buffer(0)  # serialized_state's, grown on demand
        try:
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_path), unzipdir=held.folder),
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)
            fmu.instantiate(callbacks=held.callbacks, loggingOn=True)
            self._fmu = held.fmu = fmu
            self._raw = self._bind(fmu.dll)
            self._c = fmu.component
            self._in_vr, self._in, self.inputs = self._buffers(inputs)
            self._out_vr, self._out, self.outputs = self._buffers(outputs)
            if input_values is not None:  # the inputs at initialisation, else their start values
                self.inputs[:] = input_values
            self.input_names, self.output_names = list(inputs), list(outputs)
            self.start_values = dict(start_values or {})
            self.initialize(start_time)
        except BaseException:
            self.close()
            raise

    @staticmethod
    def _bind(dll: ctypes.CDLL) -> dict[str, Any]:
        """The FMI functions of the hot path, called raw (FMPy's wrappers cost microseconds each)."""
        functions = {}
        for name, args in (("fmi2SetReal", [c_void_p, ctypes.POINTER(fmi2ValueReference), c_size_t,
                                              ctypes.POINTER(fmi2Real)]),
                           ("fmi2GetReal", [c_void_p, ctypes.POINTER(fmi2ValueReference), c_size_t,
                                            ctypes.POINTER(fmi2Real)]),
                           ("fmi2DoStep", [c_void_p, fmi2Real, fmi2Real, ctypes.c_int]),
                           ("fmi2GetFMUstate", [c_void_p, ctypes.POINTER(fmi2FMUstate)]),
                           ("fmi2SerializedFMUstateSize", [c_void_p, fmi2FMUstate, ctypes.POINTER(c_size_t)]),
                           ("fmi2SerializeFMUstate", [c_void_p, fmi2FMUstate, c_void_p, c_size_t]),
                           ("fmi2FreeFMUstate", [c_void_p, ctypes.POINTER(fmi2FMUstate)])):
            f = dll[name]  # a function object of our own: FMPy's keeps its argtypes
            f.argtypes, f.restype = args, ctypes.c_int
            functions[name] = f
        return functions

    def _buffers(self, names: Sequence[str]) -> tuple[Any, Any, np.ndarray]:
        """Value references, a value buffer (holding the start values) and its numpy view for these Reals."""
        variables = [self.variable(name) for name in names]
        vr_array = (fmi2ValueReference * len(variables))(*(v.valueReference for v in variables))
        values = (fmi2Real * len(variables))(*(float(v.start or 0.0) for v in variables))
        return vr_array, values, np.ctypeslib.as_array(values) if variables else np.zeros(0)

    def variable(self, name: str) -> Any:
        """FMPy's description of a variable; KeyError naming some valid ones if it does not exist."""
        try:
            return self.variables[name]
        except KeyError:
            raise KeyError(f"{name!r} is not a variable of this FMU; e.g. {list(self.variables)[:8]}") from None

    def _check(self, function: str, status: int) -> int:
        """Raise FmuError for fmi2Discard or worse, with the messages logged since the last check."""
        messages = list(self._messages)
        self._messages.clear()
        if status >= FMI2_FATAL:
            self._held.lost = True
        if status > 1:
            raise FmuError(function, status, messages)
        return status

    def _call(self, function: str, *args: Any) -> int:
        """An FMI function through FMPy (cold path), errors raised as FmuError."""
        try:
            getattr(self._fmu, function)(self._c, *args)
        except FMICallException as exc:
            return self._check(function, exc.status)
        return self._check(function, 0)

    def _set(self, name: str, value: Any) -> None:
        """Set one variable of any type by name."""
        v = self.variable(name)
        vr = (fmi2ValueReference * 1)(v.valueReference)
        if v.type == "Real":
            self._call("fmi2SetReal", vr, 1, (fmi2Real * 1)(float(value)))
        elif v.type == "Boolean":
            self._call("fmi2SetBoolean", vr, 1, (ctypes.c_int * 1)(int(bool(value))))
        else:
            self._call("fmi2SetInteger", vr, 1, (ctypes.c_int * 1)(int(_enumeration_value(v, value))))

    def initialize(self, start_time: float = 0.0) -> None:
        """Set up the experiment at start_time (s), apply the start values and leave initialization mode."""
        self._call("fmi2SetupExperiment", 0, 0.0, start_time, 0, 0.0)
        self._call("fmi2EnterInitializationMode")
        for name, value in self.start_values.items():
            self._set(name, value)
        if len(self.inputs):
            self.set_inputs()
        self._call("fmi2ExitInitializationMode")
        self.time = start_time

    def set_inputs(self, values: Sequence[float] | np.ndarray | None = None) -> None:
        """Send the input buffer (after copying `values` into it) to the FMU."""
        if values is not None:
            self.inputs[:] = values
        self._check("fmi2SetReal", self._raw["fmi2SetReal"](self._c, self._in_vr, len(self.inputs), self._in))

    def get_outputs(self) -> np.ndarray:
        """Read the outputs into the output buffer; returns its numpy view."""
        self._check("fmi2GetReal", self._raw["fmi2GetReal"](self._c, self._out_vr, len(self.outputs), self._out))
        return self.outputs

    def step(self, h: float, values: Sequence[float] | np.ndarray | None = None) -> np.ndarray:
        """Set the inputs (the buffer, or `values`), advance h seconds and return the outputs' view."""
        raw = self._raw
        if values is not None:
            self.inputs[:] = values
        if len(self.inputs):
            status = raw["fmi2SetReal"](self._c, self._in_vr, len(self.inputs), self._in)
            if status > 1:
                self._check("fmi2SetReal", status)
        status = raw["fmi2DoStep"](self._c, self.time, h, 1)
        if status > 1:
            self._check("fmi2DoStep", status)
        self.time += h
        status = raw["fmi2GetReal"](self._c, self._out_vr, len(self.outputs), self._out)
        if status > 1:
            self._check("fmi2GetReal", status)
        return self.outputs

    def get_state(self) -> bytes:
        """The FMU's complete state, serialised (restorable in any instance of the same FMU), with the time."""
        return np.float64(self.time).tobytes() + bytes(self.serialized_state())

    def serialized_state(self) -> memoryview:
        """The FMU's state as fmi2SerializeFMUstate writes it (no time): a view of a buffer that the next call
        re-uses, through raw FMI calls (a controller reading the FMU at every step)."""
        raw, state = self._raw, fmi2FMUstate()
        status = raw["fmi2GetFMUstate"](self._c, byref(state))
        if status > 1:
            self._check("fmi2GetFMUstate", status)
        try:
            size = c_size_t()
            status = raw["fmi2SerializedFMUstateSize"](self._c, state, byref(size))
            if status > 1:
                self._check("fmi2SerializedFMUstateSize", status)
            if len(self._state_buffer) < size.value:
                self._state_buffer = ctypes.create_string_buffer(size.value)
            status = raw["fmi2SerializeFMUstate"](self._c, state, self._state_buffer, size)
            if status > 1:
                self._check("fmi2SerializeFMUstate", status)
        finally:
            raw["fmi2FreeFMUstate"](self._c, byref(state))
        return memoryview(self._state_buffer)[:size.value]

    def set_state(self, data: bytes) -> None:
        """Restore a state from get_state (time included)."""
        time, blob = float(np.frombuffer(data[:8], dtype=np.float64)[0]), data[8:]
        state = fmi2FMUstate()
        buffer = ctypes.create_string_buffer(blob, len(blob))
        self._call("fmi2DeSerializeFMUstate", buffer, len(blob), byref(state))
        try:
            self._call("fmi2SetFMUstate", state)
        finally:
            self._call("fmi2FreeFMUstate", byref(state))
        self.time = time

    def reset(self, start_values: Mapping[str, Any] | None = None, start_time: float = 0.0) -> None:
        """fmi2Reset, then initialise again (with new start values if given)."""
        self._call("fmi2Reset")
        if start_values is not None:
            self.start_values = dict(start_values)
        self.initialize(start_time)

    def close(self) -> None:
        """Terminate and free the instance (not one answered fmi2Fatal), and remove the extracted FMU."""
        self._release()
        self._fmu = None

    def __enter__(self) -> "FmuStepper":
        """The stepper itself (closed on leaving the block)."""
        return self

    def __exit__(self, *exc: Any) -> None:
        """Close the instance."""
        self.close()
