"""The one step of a building model, x' = F z, for one building or a batch: the readable reference.

z is laid out by `stepvector.StepLayout`: the state, the weather, the nominal occupants' heat per person, then
the heat blocks (the envelope's sources, the air nodes' heat, its film and long-wave corrections). F is the
exact discretisation of the continuous model over the step, with the map of the heat blocks to the state
nodes folded in (`transition`). The native env, the vector env, both FMU runtimes, `simulate`, the
validation harness and MPC call `Step.step`; the C step (`bear_fmu/native`) computes the same z and product.
"""

from __future__ import annotations

import numpy as np

from .discretize import DiscreteStateSpace
from .occupancy import LINEAR_T, sensible_heat_nonlinear
from .statespace import N_WEATHER_INPUTS


def heat_map(model) -> np.ndarray:
    """(states, len(tail)): the heat per state node (W) of z's heat blocks (`StepLayout.tail`)."""
    if model.gains is not None:
        return model.gains.heat_map
    return np.eye(model.n_states, model.n_zones)


def transition(model, d: DiscreteStateSpace) -> np.ndarray:
    """F (states, len(z)) with x' = F z for the step of d: A_d, the weather's columns, the nominal occupants'
    heat per person (B_heat @ full_occ) and B_heat @ heat_map for the heat blocks."""
    b_heat = d.B_d[:, N_WEATHER_INPUTS:]
    return np.hstack([d.A_d, d.B_d[:, :N_WEATHER_INPUTS], (b_heat[:, :model.n_zones] @ model.full_occ)[:, None],
                      b_heat @ heat_map(model)])


class Step:
    """Steps one building (x of shape (n,)) or a batch of copies ((N, n)) over dt seconds.

    `step(t, x, T_out, T_ground, ghi, dni, dhi, q_air, activity, occupants, internal_gains, people)`: the
    weather in degC and W/m2 (scalars, or (N,) for a batch), q_air the heat per zone air node in W (HVAC and
    other gains, (m,) or (N, m)), activity in W/person, occupants (people per zone) replacing the nominal
    full_occ for the step; under the envelope physics the model's own gains (schedules, solar, airflows,
    films) join in (internal_gains: lights and equipment; people: the scheduled occupants).
    """

    def __init__(self, model, d: DiscreteStateSpace):
        lay = model.layout
        self.layout = lay
        self.n, self.m, self.dt = lay.n_states, lay.n_zones, d.dt
        self.full_occ = model.full_occ
        self.F = transition(model, d)
        self._FT: np.ndarray | None = None  # F transposed, contiguous: a batch's product Z @ F.T
        self._gains = model.gains
        self._w, self._o = lay.index("weather"), lay.index("occupants")
        self._air = lay.slice("air")
        self._inv_m = 1.0 / self.m
        self._buffers: dict[int, tuple[np.ndarray, ...]] = {}

    def _vector(self, copies: int) -> tuple[np.ndarray, ...]:
        """The step vector of a batch of `copies` (0: one building) and its views, made once per batch size:
        views made in the step would cost a view object at every call."""
        buffers = self._buffers.get(copies)
        if buffers is None:
            z = np.zeros((copies, self.layout.size) if copies else self.layout.size)
            occ = np.zeros((copies, self.m) if copies else self.m)
            buffers = self._buffers[copies] = (z, z[..., :self.n], z[..., :self.m], z[..., self._air], occ)
        return buffers

    def _occupant_heat(self, z: np.ndarray, air: np.ndarray, occ: np.ndarray, activity, t_mean,
                       occupants: np.ndarray | None) -> None:
        """Write the occupants' heat into z: the nominal occupants' column, or these occupants' heat per zone."""
        q_nl = sensible_heat_nonlinear(activity, t_mean)
        if occupants is None:
            z[..., self._o] = q_nl
            return
        # Occupant heat beyond the nominal: n q_nl + (n - n_nom) c4 Tm, without temporaries.
        z[..., self._o] = 0.0
        np.subtract(occupants, self.full_occ, out=occ)
        occ *= _column(LINEAR_T * t_mean)
        air += occ
        np.multiply(occupants, _column(q_nl), out=occ)
        air += occ

    def vector(self, t, x: np.ndarray, t_out, t_ground, ghi, dni=0.0, dhi=0.0, q_air: np.ndarray | None = None,
               activity=120.0, occupants: np.ndarray | None = None, internal_gains: bool = True,
               people: bool = True) -> np.ndarray:
        """The step vector z of the step from t s (since 1 January 00:00): a view of this step's buffer."""
        x = np.asarray(x, dtype=float)
        z, z_x, z_air0, air, occ = self._vector(x.shape[0] if x.ndim == 2 else 0)
        z_x[...] = x
        w = self._w
        z[..., w] = t_out
        z[..., w + 1] = t_ground
        z[..., w + 2] = ghi
        if x.ndim == 1:  # Python floats: a numpy reduction costs microseconds
            t_mean = float(z_air0.sum()) * self._inv_m
        else:
            t_mean = z_air0.sum(axis=1) * self._inv_m
        if q_air is None:
            air[...] = 0.0
        else:
            air[...] = q_air
        if self._gains is not None:
            self._gains.fill(z, t, dni, dhi, internal_gains, people)
        self._occupant_heat(z, air, occ, activity, t_mean, occupants)
        return z

    def step(self, t, x: np.ndarray, t_out, t_ground, ghi, dni=0.0, dhi=0.0, q_air: np.ndarray | None = None,
             activity=120.0, occupants: np.ndarray | None = None, internal_gains: bool = True, people: bool = True,
             out: np.ndarray | None = None) -> np.ndarray:
        """The state (degC) after dt from state x at t (see the class); `out` may be x itself."""
        z = self.vector(t, x, t_out, t_ground, ghi, dni, dhi, q_air, activity, occupants, internal_gains, people)
        if z.ndim == 1:
            return self.F @ z if out is None else np.dot(self.F, z, out=out)
        if self._FT is None:
            self._FT = np.ascontiguousarray(self.F.T)
        return z @ self._FT if out is None else np.matmul(z, self._FT, out=out)

    def response(self, t, x: np.ndarray, t_out, t_ground, ghi, dni=0.0, dhi=0.0, q_air: np.ndarray | None = None,
                 activity=120.0, occupants: np.ndarray | None = None, internal_gains: bool = True,
                 people: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(the state after the step, as `step` gives it; per zone the share of one more W at its air node that
        stays there): the step is affine in q_air, the next state changing by F[:, air_j] * share_j per W at
        zone j (1 without airflows; the envelope's airflow term takes the rest to outdoors)."""
        args = (t, x, t_out, t_ground, ghi, dni, dhi)
        if self._gains is None:
            return (self.step(*args, q_air, activity, occupants, internal_gains, people),
                    np.ones(np.shape(x)[:-1] + (self.m,)))
        more = 1.0 if q_air is None else np.asarray(q_air, dtype=float) + 1.0
        shifted = self.vector(*args, more, activity, occupants, internal_gains, people)[..., self._air].copy()
        z = self.vector(*args, q_air, activity, occupants, internal_gains, people)
        share = shifted - z[..., self._air]
        return (self.F @ z if z.ndim == 1 else z @ self.F.T), share


def _column(value):
    """A per-copy value as a column (N, 1) to scale rows; a scalar stays a scalar."""
    return value[:, None] if np.ndim(value) else value
