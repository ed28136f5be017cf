"""The environment's step in C (env_step.c) through ctypes: an action to HVAC heat, the building's C step, the
comfort error and the next observation in one call; `bear_fmu.env.task.BuildingTask` is its reference."""

from __future__ import annotations

import ctypes

import numpy as np

from .cstep import CStep

OCCUPANTS = ("none", "scheduled", "sensible", "nonlinear")  # env_step.h's enum bear_occupants, in its order
_P = ctypes.c_void_p
_I = ctypes.c_int


class _Env(ctypes.Structure):
    """env_step.h's bear_env, field for field."""

    _fields_ = [("model", _P), ("m", _I), ("steps", _I), ("observation", _I), ("occupant_offset", _I),
                ("discrete", _I), ("classic", _I), ("occupants", _I), ("dt", ctypes.c_double),
                ("ac_map", _P), ("q_scale", _P), ("target", _P), ("occupant_weights", _P), ("times", _P),
                ("site", _P), ("table", _P), ("states", _P * 2), ("action", _P), ("command", _P), ("magnitude", _P),
                ("q_hvac", _P), ("error", _P), ("obs", _P), ("summary", _P)]


class EnvKernel:
    """An environment's step in C over a CStep's building and two state buffers (n each, a step goes from one to
    the other); after `step`, `command`, `magnitude`, `q_hvac`, `error`, `obs` and `summary` (||command||,
    ||error|| in K, energy in J, clipped 1 or 0) hold its results (arrays this kernel owns and overwrites).

    The series: times (steps, s since 1 January), site (steps, 6: T_out, T_ground degC, ghi, dni, dhi W/m2,
    activity W/person), table (steps, observation: the exogenous part of each step's observation).
    """

    def __init__(self, step: CStep, states: tuple[np.ndarray, np.ndarray], *, ac_map: np.ndarray,
                 q_scale: np.ndarray, target: np.ndarray, occupant_weights: np.ndarray, times: np.ndarray,
                 site: np.ndarray, table: np.ndarray, occupant_offset: int, occupants: str, discrete: bool,
                 classic: bool):
        if occupants not in OCCUPANTS:
            raise ValueError(f"occupants must be one of {OCCUPANTS}, got {occupants!r}")
        m, n = step.m, step.n
        steps, size = np.shape(table)
        if np.shape(site) != (steps, 6) or np.shape(times) != (steps,):
            raise ValueError(f"times ({steps},) and site ({steps}, 6) must match the table's {steps} steps, got "
                             f"{np.shape(times)} and {np.shape(site)}")
        if any(s.shape != (n,) or s.dtype != np.float64 or not s.flags.c_contiguous for s in states):
            raise ValueError(f"the two states must be C-contiguous float64 arrays of {n} states")
        self._step = step  # its bear_model must outlive this kernel
        self._states = states
        inputs = [np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=np.float64), shape))
                  for v, shape in ((ac_map, (m,)), (q_scale, (m,)), (target, (m,)), (occupant_weights, (m,)),
                                   (times, (steps,)), (site, (steps, 6)), (table, (steps, size)))]
        self._inputs = inputs  # kept: the C struct points into them
        self.action, self.command, self.magnitude, self.q_hvac, self.error = (np.zeros(m) for _ in range(5))
        self.obs, self.summary = np.zeros(size), np.zeros(4)
        address = [a.ctypes.data for a in inputs]
        self._env = _Env(step.kernel.ptr, m, steps, size, int(occupant_offset), bool(discrete), bool(classic),
                         OCCUPANTS.index(occupants), step.dt, *address, (_P * 2)(*(s.ctypes.data for s in states)),
                         *(a.ctypes.data for a in (self.action, self.command, self.magnitude, self.q_hvac,
                                                   self.error, self.obs, self.summary)))
        self._address = ctypes.addressof(self._env)
        self._run = step.kernel.lib.bear_env_step

    def step(self, k: int, first: int) -> int:
        """Step k of the series from states[first] into the other, the action read from `action`: 0; 1 where the
        action has a NaN or infinite entry (nothing stepped); ValueError where k is outside the series or the
        building step failed."""
        status = self._run(self._address, k, first)
        if status == 2:
            raise ValueError(f"step {k} is outside the series of {self._env.steps} steps (the last has no next), "
                             f"or state {first} is not 0 or 1")
        if status < 0:
            raise ValueError(self._step.kernel.error())
        return status
