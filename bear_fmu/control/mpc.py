"""Model predictive control of a BEAR building: the env's own model, perfect weather forecasts, cvxpy."""

from __future__ import annotations

import cvxpy as cp
import gymnasium as gym
import numpy as np

from ..env.rewards import L2Reward
from ..native import stepper


class MPCController:
    """Receding-horizon control minimising the env's L2 objective over `horizon` steps.

    At each call it solves, from the env's current state x_0 (all nodes) and step k,
        min sum_{t<H} w_c ||ac (x_{t+1} - target)||_2 + w_e ||ac u_t||_2
        s.t. x_{t+1} = A_d x_t + B_d [weather_{k+t}, g_t Q(u_t) + q_{k+t}, occupants_{k+t}], -1 <= u_t <= 1,
    the sum of the env's rewards over the horizon, and applies u_0. The weights are the env's L2Reward's
    unless given. The weather is the series the env will use (a perfect forecast); the occupants'
    nonlinear heat is held at the current mean temperature (exact without occupants).
    Envelope physics: q_{k+t} is the model's node heat of the disturbances (gains, solar, airflows, films)
    and g_t the air nodes' share of HVAC heat it keeps (the step is affine in the HVAC heat), both the model's
    own step (`Step.response`) from the state x_0 held over the horizon: the first step's prediction is exact.
    """

    def __init__(self, env: gym.Env, horizon: int = 12, weights: tuple[float, float] | None = None,
                 solver: str = cp.CLARABEL):
        base = env.unwrapped
        task = self.task = base.task
        self.env = base
        if not (isinstance(horizon, (int, np.integer)) and horizon >= 1):
            raise ValueError(f"horizon must be a positive number of steps, got {horizon!r}")
        if weights is None:
            if not isinstance(task.reward, L2Reward):
                raise ValueError("a custom reward has no L2 weights: pass weights=(energy, comfort)")
            weights = (task.reward.energy_weight, task.reward.comfort_weight)
        if base.state.shape != (task.model.n_states,):
            raise ValueError("MPC predicts from the full model state, which this backend does not expose (the "
                             "FMU shows the zone temperatures only): use backend='native' for envelope physics")
        self.horizon, self.solver = int(horizon), solver
        n = task.model.n_states
        self._step = stepper(task.model, task.settings.dt)
        lay = self._step.layout
        a_d = self._step.F[:, lay.slice("state")]
        self._A_T = np.ascontiguousarray(a_d.T)
        self._hvac = np.flatnonzero(task.ac_map)
        ac = task.ac_map[self._hvac]

        H, h = self.horizon, len(self._hvac)
        self._x0 = cp.Parameter(n, name="x0")
        self._disturbance = cp.Parameter((n, H), name="disturbance")
        # The next state per unit command at each step of the horizon (Step.response, which the envelope's
        # airflows and films make depend on the step).
        self._gain = [cp.Parameter((n, h), name=f"hvac_gain_{t}") for t in range(H)]
        self._u = cp.Variable((h, H), name="u")
        x = cp.Variable((n, H), name="x")
        constraints = [self._u >= -1.0, self._u <= 1.0]
        cost = 0
        previous = self._x0
        for t in range(H):
            constraints.append(x[:, t] == a_d @ previous + self._gain[t] @ self._u[:, t] + self._disturbance[:, t])
            err = cp.multiply(ac, x[self._hvac, t] - task.target[self._hvac])
            cost += weights[1] * cp.norm(err, 2) + weights[0] * cp.norm(cp.multiply(ac, self._u[:, t]), 2)
            previous = x[:, t]
        self._problem = cp.Problem(cp.Minimize(cost), constraints)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The action for the env's current state (the observation is not needed: the model knows it)."""
        base, task = self.env, self.task
        x0 = base.state
        k = base.step_index
        f = task.forcing
        idx = np.minimum(np.arange(k, k + self.horizon), len(f.activity) - 1)
        # The step from x0 at every step of the horizon: its free end state less A_d x0 is the disturbance.
        free, per_w = self._step.response(task.times[idx], np.tile(x0, (len(idx), 1)), f.t_out[idx],
                                          f.t_ground[idx], f.ghi[idx], f.dni[idx], f.dhi[idx],
                                          activity=f.activity[idx])
        self._x0.value = x0
        self._disturbance.value = (free - x0 @ self._A_T).T
        per_command = per_w[:, :, self._hvac] * task.q_scale[self._hvac]
        for gain, b in zip(self._gain, per_command):
            gain.value = b
        self._problem.solve(solver=self.solver)
        if self._u.value is None:
            raise RuntimeError(f"MPC problem at step {k}: solver status {self._problem.status}")
        command = np.zeros(task.n_zones)
        command[self._hvac] = self._u.value[:, 0]
        return task.action_from_command(command)
