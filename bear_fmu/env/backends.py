"""Backends of the building environment: what advances the building one step (the model itself, or an FMU)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import numpy as np

from ..model import BuildingModel, Step
from ..native import CStep, stepper
from ..native.envstep import EnvKernel

if TYPE_CHECKING:
    from .task import BuildingTask

WEATHER_INPUTS = ("T_out", "T_ground", "ghi", "dni", "dhi", "activity")  # FMU inputs, in step()'s order


class Backend(ABC):
    """Advances one building by steps of dt; the environment owns inputs, actions and rewards.

    `reset` and `step` return the zone temperatures (degC) in an array the backend owns. Backends alternate
    two buffers, so a returned array stays valid until the second call after it (the env keeps the previous
    temperatures without a copy).
    """

    @abstractmethod
    def reset(self, x0: np.ndarray, t0: float) -> np.ndarray:
        """Restart from the state x0 (degC) at t0 s since 1 January 00:00; the zone temperatures."""

    @abstractmethod
    def step(self, t: float, t_out: float, t_ground: float, ghi: float, dni: float, dhi: float, activity: float,
             q_hvac: np.ndarray) -> np.ndarray:
        """One step from t s since 1 January: weather (degC, W/m2), activity (W/person), HVAC heat per zone
        (W); the zone temperatures."""

    @property
    @abstractmethod
    def state(self) -> np.ndarray:
        """A copy of the model state (degC)."""

    def close(self) -> None:
        """Release what the backend holds."""


class NativeBackend(Backend):
    """The model stepped directly: one matrix-vector product a step (and the envelope's node heat), no FMI.

    Given the env's task, where the C step is built, it also takes the env's whole step in C (`step_env`).
    """

    def __init__(self, model: BuildingModel, dt: float, task: "BuildingTask | None" = None):
        n, m = model.n_states, model.n_zones
        self._stepper = stepper(model, dt)
        self._states = (np.zeros(n), np.zeros(n))
        self._zones = (self._states[0][:m], self._states[1][:m])
        self._i = 0
        self.fused = None if task is None or not isinstance(self._stepper, CStep) else \
            _env_kernel(task, self._stepper, self._states)

    @property
    def step_function(self) -> Step:
        """The model's step this backend takes (the C step where it was built)."""
        return self._stepper

    def reset(self, x0: np.ndarray, t0: float) -> np.ndarray:
        """Restart from the state x0 (degC; the time is the env's to pass at each step); the zone temperatures."""
        self._i = 0
        self._states[0][:] = x0
        return self._zones[0]

    def step(self, t: float, t_out: float, t_ground: float, ghi: float, dni: float, dhi: float, activity: float,
             q_hvac: np.ndarray) -> np.ndarray:
        """One step; the zone temperatures."""
        i, j = self._i, 1 - self._i
        self._stepper.step(t, self._states[i], t_out, t_ground, ghi, dni, dhi, q_hvac, activity,
                           out=self._states[j])
        self._i = j
        return self._zones[j]

    @property
    def state(self) -> np.ndarray:
        """A copy of the model state (degC, zone air first, then the envelope mass)."""
        return self._states[self._i].copy()

    def step_env(self, action: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The env's step k of its series in C (`fused`: the command, this step, the error and the next observation,
        left in its arrays); the zone temperatures before and after, or None for an action with a NaN or infinite
        entry (nothing stepped)."""
        fused = self.fused
        fused.action[:] = action
        i = self._i
        if fused.step(k, i):
            return None
        self._i = 1 - i
        return self._zones[i], self._zones[1 - i]


def _env_kernel(task: "BuildingTask", step: CStep, states: tuple[np.ndarray, np.ndarray]) -> EnvKernel:
    """The env's step in C on these state buffers, with the task's commands, series, observation and occupants."""
    if task.envelope:
        occupants = "scheduled"
    elif task.occupied:
        occupants = "nonlinear" if task.classic else "sensible"
    else:
        occupants = "none"
    f = task.forcing
    return EnvKernel(step, states, ac_map=task.ac_map, q_scale=task.q_scale, target=task.target,
                     occupant_weights=task.occupant_weights, times=task.times,
                     site=np.column_stack([f.weather(WEATHER_INPUTS[:5]), f.activity]), table=task.table,
                     occupant_offset=task.layout.occupants.start, occupants=occupants, discrete=task.discrete,
                     classic=task.classic)


class FmuBackend(Backend):
    """The building's FMU (built by fmu_build, cached) stepped through FMPy with preallocated buffers.

    The FMU takes its weather from the env (use_embedded_weather false), its occupants at the nominal
    full_occ and no other gains. Its clock starts at 0 s with each episode, except under the envelope
    physics, whose schedules and solar depend on the time of year: there it starts at the episode's time
    (s since 1 January 00:00), and the FMU adds the building's scheduled gains and occupants itself.
    `reset` restores the FMU state saved after the first initialisation at that start (a new T_start
    re-initialises the same instance).
    """

    def __init__(self, task: "BuildingTask"):
        if task.warmup_days:
            raise ValueError("the FMU starts its envelope mass from T_start: warmup_days needs backend='native'")
        from fmu_build import fmu_for

        from ..fmu import FmuStepper

        self.dt = task.settings.dt
        m = self.m = task.n_zones
        self._timed = task.envelope
        zone = [f"zone[{i}]." for i in range(1, m + 1)]
        inputs = list(WEATHER_INPUTS) + [z + "occupants" for z in zone] + [z + "Q_hvac" for z in zone] + \
            [z + "Q_other" for z in zone]
        self._t_start_names = [z + "T_start" for z in zone]
        path = fmu_for(task.spec, task.weather, task.settings, ground=task.ground12)
        self._fmu = FmuStepper(path, inputs=inputs, outputs=[z + "T" for z in zone],
                               start_values=self._start_values(task.x0))
        self._inputs = self._fmu.inputs
        self._inputs[len(WEATHER_INPUTS):len(WEATHER_INPUTS) + m] = task.model.full_occ
        self._q_hvac = self._inputs[len(WEATHER_INPUTS) + m:len(WEATHER_INPUTS) + 2 * m]
        self._x0 = task.x0.copy()
        self._initial = {0.0: self._fmu.get_state()}  # start time -> the state after initialisation from x0
        self._zones = (np.zeros(m), np.zeros(m))
        self._i = 0

    def _start_values(self, x0: np.ndarray) -> dict[str, object]:
        """Start values for a start state: the zone temperatures (the FMU places any mass nodes from them the
        way the task does), and the weather from the env."""
        return {"use_embedded_weather": False, **dict(zip(self._t_start_names, x0[: self.m].tolist()))}

    def reset(self, x0: np.ndarray, t0: float) -> np.ndarray:
        """Restore the initial FMU state at t0 (initialise for a new start); the zone temperatures.

        Without the envelope physics the clock restarts at 0 whatever t0: that physics does not depend on
        the time of year.
        """
        t0 = float(t0) if self._timed else 0.0
        default = np.array_equal(x0, self._x0)
        if default and t0 in self._initial:
            self._fmu.set_state(self._initial[t0])
        else:
            self._fmu.reset(self._start_values(x0), start_time=t0)
            if default:
                self._initial[t0] = self._fmu.get_state()
        self._i = 0
        self._zones[0][:] = self._fmu.get_outputs()
        return self._zones[0]

    def step(self, t: float, t_out: float, t_ground: float, ghi: float, dni: float, dhi: float, activity: float,
             q_hvac: np.ndarray) -> np.ndarray:
        """One do_step of dt with these inputs; the zone temperatures."""
        inputs = self._inputs
        inputs[0], inputs[1], inputs[2], inputs[3], inputs[4], inputs[5] = t_out, t_ground, ghi, dni, dhi, activity
        self._q_hvac[:] = q_hvac
        self._i = j = 1 - self._i
        zones = self._zones[j]
        zones[:] = self._fmu.step(self.dt)
        return zones

    @property
    def state(self) -> np.ndarray:
        """A copy of the state: the zone temperatures (degC), the FMU's outputs."""
        return self._zones[self._i].copy()

    def close(self) -> None:
        """Free the FMU instance."""
        self._fmu.close()


BACKENDS = ("fmu", "native")


def make_backend(name: str, task: "BuildingTask") -> Backend:
    """The backend of a task by name: "fmu" (FMPy steps the building's FMU) or "native"."""
    if name == "native":
        return NativeBackend(task.model, task.settings.dt, task)
    if name == "fmu":
        return FmuBackend(task)
    raise ValueError(f"backend must be one of {BACKENDS}, got {name!r}")
