"""An independent reference for the one step: the discretised state space driven by a heat flow per node."""

from __future__ import annotations

import numpy as np

from bear_fmu.model import BuildingModel
from bear_fmu.model.occupancy import LINEAR_T, sensible_heat_nonlinear
from bear_fmu.model.statespace import N_WEATHER_INPUTS


class NodeHeatStep:
    """x' = A_d x + B_d [T_out, T_ground, ghi, Q] with Q a heat flow per node (W, a shorter q fills the first
    nodes) plus the occupants' heat as BEAR takes it: the nominal full_occ's heat beyond its term in A, or that
    of `occupants` replacing them. No step vector and no F: what `Step` must equal."""

    def __init__(self, model: BuildingModel, dt: float):
        d = model.discrete(dt)
        self.m, self.n = model.n_zones, model.n_states
        self.A_d, self.B_w, self.B_q = d.A_d, d.B_d[:, :N_WEATHER_INPUTS], d.B_d[:, N_WEATHER_INPUTS:]
        self.full_occ = model.full_occ

    def step(self, x: np.ndarray, t_out: float, t_ground: float, ghi: float, q: np.ndarray | None = None,
             activity: float = 120.0, occupants: np.ndarray | None = None) -> np.ndarray:
        """The state after the step (degC)."""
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
        return self.A_d @ x + self.B_w @ np.array([t_out, t_ground, ghi]) + self.B_q @ heat
