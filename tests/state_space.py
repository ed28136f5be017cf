"""An independent reference for the one step: the discretised state space driven by a heat flow per node."""

from __future__ import annotations

import numpy as np

from bear_fmu.model import BuildingModel
from bear_fmu.model.discretize import ramp
from bear_fmu.model.occupancy import LINEAR_T, sensible_heat_nonlinear
from bear_fmu.model.statespace import N_WEATHER_INPUTS


class NodeHeatStep:
    """x' = A_d x + B_d [T_out, T_ground, ghi, Q] with Q a heat flow per node (W, a shorter q fills the first
    nodes) plus the occupants' heat as BEAR takes it: the nominal full_occ's heat beyond its term in A, or that
    of `occupants` replacing them. No step vector and no F: what `Step` must equal. With `end`, the weather and
    Q ramp linearly to their values at the step's end (B_ramp from the augmented exponential, not the modes),
    the occupants' heat to its value at end's state (by default x's)."""

    def __init__(self, model: BuildingModel, dt: float):
        d = model.discrete(dt)
        self.m, self.n = model.n_zones, model.n_states
        self.A_d, self.B_w, self.B_q = d.A_d, d.B_d[:, :N_WEATHER_INPUTS], d.B_d[:, N_WEATHER_INPUTS:]
        self.B_ramp = ramp(model.ss, dt)
        self.full_occ = model.full_occ
        self.model, self.dt = model, dt

    def step(self, x: np.ndarray, t_out: float, t_ground: float, ghi: float, q: np.ndarray | None = None,
             activity: float = 120.0, occupants: np.ndarray | None = None,
             end: tuple | None = None) -> np.ndarray:
        """The state after the step (degC); end: (T_out, ghi, q[, state]) at the step's end, T_ground held."""
        u0 = np.concatenate([[t_out, t_ground, ghi], self._heat(x, q, activity, occupants)])
        x_next = self.A_d @ x + self.B_w @ u0[:N_WEATHER_INPUTS] + self.B_q @ u0[N_WEATHER_INPUTS:]
        if end is None:
            return x_next
        x_end = end[3] if len(end) > 3 else x
        u1 = np.concatenate([[end[0], t_ground, end[1]], self._heat(x_end, end[2], activity, occupants)])
        return x_next + self.B_ramp @ (u1 - u0)

    def ramped(self, t: float, x: np.ndarray, w, w1, q_air: np.ndarray | None = None, activity: float = 120.0,
               occupants: np.ndarray | None = None, gains: bool = True, people: bool = True) -> np.ndarray:
        """The FMU's step under its embedded weather from t s: the weather w (a `WeatherSeries.at`) ramping to w1 at
        the step's end, the model's node heat to its value at the end state, which the step with the end's heat
        at x predicts (Heun's predictor-corrector)."""
        node_heat = self.model.node_heat
        q = node_heat(t, x, w.dry_bulb, w.ground, w.ghi, w.dni, w.dhi, q_air=q_air, internal_gains=gains,
                      people=people)
        x_end = x
        for _ in range(2):
            q_end = node_heat(t, x_end, w1.dry_bulb, w.ground, w1.ghi, w1.dni, w1.dhi, q_air=q_air,
                              internal_gains=gains, people=people, later=self.dt)
            x_end = self.step(x, w.dry_bulb, w.ground, w.ghi, q, activity, occupants,
                              end=(w1.dry_bulb, w1.ghi, q_end, x_end))
        return x_end

    def _heat(self, x: np.ndarray, q: np.ndarray | None, activity: float, occupants: np.ndarray | None) -> np.ndarray:
        """The heat per node (W): q and the occupants' heat at the state x."""
        m = self.m
        heat = np.zeros(self.n)
        if q is not None:
            heat[: len(q)] = q
        t_mean = float(np.mean(x[:m]))
        q_nl = sensible_heat_nonlinear(activity, t_mean)
        if occupants is None:
            heat[:m] += self.full_occ * q_nl
        else:
            occupants = np.asarray(occupants, dtype=float)
            heat[:m] += (occupants - self.full_occ) * LINEAR_T * t_mean + occupants * q_nl
        return heat
