"""The one step of a building model, x' = F z, for one building or a batch: the readable reference.

z is laid out by `stepvector.StepLayout`: the state, the weather, the nominal occupants' heat per person, then
the heat blocks (the envelope's sources, the air nodes' heat, its film and long-wave corrections). F is the
exact discretisation of the continuous model over the step, with the map of the heat blocks to the state
nodes folded in (`transition`). The native env, the vector env, both FMU runtimes, `simulate`, the
validation harness and MPC call `Step.step`; the C step (`bear_fmu/native`) computes the same z and product.

Under a first-order hold (`step(..., end=...)`, the FMU's embedded weather) the step adds G (z1 - z0): z1 the
vector of the step's end (its weather, its sun; t's hour's schedules) and G the ramp's transition
(`discretize.ramp`), with no state columns. What z holds of the state (films, long-wave, airflows, the
occupants' polynomial) ramps too, between the start state's and the end state's, the end state predicted by the
step with z1 at the start state (Heun's predictor-corrector): second order in the step where holding them at the
start state is first order (0.88 K at 3600 s against 10 s in OfficeMedium's week, validation/results/step_size.md).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from .discretize import DiscreteStateSpace, Modes, phi, ramp_phi
from .occupancy import LINEAR_T, sensible_heat_nonlinear
from .statespace import N_WEATHER_INPUTS


def heat_map(model) -> np.ndarray:
    """(states, len(tail)): the heat per state node (W) of z's heat blocks (`StepLayout.tail`)."""
    if model.gains is not None:
        return model.gains.heat_map
    return np.eye(model.n_states, model.n_zones)


def input_columns(model, b: np.ndarray) -> np.ndarray:
    """(states, len(z) - states): z's columns after the state of an input matrix b over [weather, heat per node]:
    the weather's columns, the nominal occupants' heat per person (b_heat @ full_occ), b_heat @ heat_map."""
    b_heat = b[:, N_WEATHER_INPUTS:]
    return np.hstack([b[:, :N_WEATHER_INPUTS], (b_heat[:, :model.n_zones] @ model.full_occ)[:, None],
                      b_heat @ heat_map(model)])


def transition(model, d: DiscreteStateSpace) -> np.ndarray:
    """F (states, len(z)) with x' = F z for the step of d: A_d, then `input_columns` of B_d."""
    return np.hstack([d.A_d, input_columns(model, d.B_d)])


class Step:
    """Steps one building (x of shape (n,)) or a batch of copies ((N, n)) over dt seconds.

    `step(t, x, T_out, T_ground, ghi, dni, dhi, q_air, activity, occupants, internal_gains, people)`: the
    weather in degC and W/m2 (scalars, or (N,) for a batch), q_air the heat per zone air node in W (HVAC and
    other gains, (m,) or (N, m)), activity in W/person, occupants (people per zone) replacing the nominal
    full_occ for the step; under the envelope physics the model's own gains (schedules, solar, airflows,
    films) join in (internal_gains: lights and equipment; people: the scheduled occupants).
    """

    def __init__(self, model, d: DiscreteStateSpace):
        self._init_layout(model, d.dt)
        self.F = transition(model, d)
        self._FT: np.ndarray | None = None  # F transposed, contiguous: a batch's product Z @ F.T
        # the ramp's transition without its (zero) state columns
        self._G = None if d.B_ramp is None else input_columns(model, d.B_ramp)

    def _init_layout(self, model, dt: float) -> None:
        lay = model.layout
        self.layout = lay
        self.n, self.m, self.dt = lay.n_states, lay.n_zones, float(dt)
        self.full_occ = model.full_occ
        self._gains = model.gains
        self._w, self._o = lay.index("weather"), lay.index("occupants")
        self._air = lay.slice("air")
        self._heat = slice(self._air.start, lay.slice("films").stop)  # what one more W at an air node changes
        self._inv_m = 1.0 / self.m
        self._heat_F: dict[bool, np.ndarray] = {}  # F's rows over `_heat` (`_heat_rows`)
        self._owner: sparse.csr_matrix | None = None  # the zone of each of `_heat`'s entries (`_heat_owner`)
        self._buffers: dict[tuple[int, int], tuple[np.ndarray, ...]] = {}

    def _vector(self, copies: int, slot: int = 0) -> tuple[np.ndarray, ...]:
        """The step vector of a batch of `copies` (0: one building) and its views, made once per batch size and
        slot (1: a ramp's end): views made in the step would cost a view object at every call."""
        buffers = self._buffers.get((copies, slot))
        if buffers is None:
            z = np.zeros((copies, self.layout.size) if copies else self.layout.size)
            occ = np.zeros((copies, self.m) if copies else self.m)
            buffers = self._buffers[copies, slot] = (z, z[..., :self.n], z[..., :self.m], z[..., self._air], occ)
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
               people: bool = True, later: float = 0.0, slot: int = 0) -> np.ndarray:
        """The step vector z of the step from t s (since 1 January 00:00): a view of this step's buffer (slot 1:
        another). later (s): the vector of the hold's end within t's hour (the sun that much later)."""
        x = np.asarray(x, dtype=float)
        z, z_x, z_air0, air, occ = self._vector(x.shape[0] if x.ndim == 2 else 0, slot)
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
            self._gains.fill(z, t, dni, dhi, internal_gains, people, later)
        self._occupant_heat(z, air, occ, activity, t_mean, occupants)
        return z

    def step(self, t, x: np.ndarray, t_out, t_ground, ghi, dni=0.0, dhi=0.0, q_air: np.ndarray | None = None,
             activity=120.0, occupants: np.ndarray | None = None, internal_gains: bool = True, people: bool = True,
             out: np.ndarray | None = None, end: tuple[float, float, float, float] | None = None) -> np.ndarray:
        """The state (degC) after dt from state x at t (see the class); `out` may be x itself. end: (T_out, ghi,
        dni, dhi) at t + dt, one building: the weather ramps linearly to it over the step (first-order hold;
        the step must lie within t's hour, whose schedules and ground temperature it holds), z's heat of the state
        to its value at the predicted end state (see the module)."""
        z = self.vector(t, x, t_out, t_ground, ghi, dni, dhi, q_air, activity, occupants, internal_gains, people)
        if end is None:
            return self._product(z, out)
        if z.ndim != 1:
            raise ValueError("a first-order hold (end=...) steps one building, not a batch")
        t_out1, ghi1, dni1, dhi1 = end
        held = self._product(z, None)
        predicted = x
        for _ in range(2):  # the predictor, at the start state, then the corrector, at the predicted end state
            z1 = self.vector(t, predicted, t_out1, t_ground, ghi1, dni1, dhi1, q_air, activity, occupants,
                             internal_gains, people, later=self.dt, slot=1)
            z1[self.n:] -= z[self.n:]
            predicted = held + self._ramp(z1[self.n:])
        return _into(predicted, out)

    def _product(self, z: np.ndarray, out: np.ndarray | None) -> np.ndarray:
        """F z for one vector (size,) or a batch (N, size)."""
        if z.ndim == 1:
            return self.F @ z if out is None else np.dot(self.F, z, out=out)
        if self._FT is None:
            self._FT = np.ascontiguousarray(self.F.T)
        return z @ self._FT if out is None else np.matmul(z, self._FT, out=out)

    def _ramp(self, dz: np.ndarray) -> np.ndarray:
        """G dz, dz the change of z's entries after the state over the step."""
        if self._G is None:
            raise ValueError(f"this step of {self.dt} s holds no first-order hold: make it with ramp=True")
        return self._G @ dz

    def response(self, t, x: np.ndarray, t_out, t_ground, ghi, dni=0.0, dhi=0.0, q_air: np.ndarray | None = None,
                 activity=120.0, occupants: np.ndarray | None = None, internal_gains: bool = True,
                 people: bool = True, air_rows: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(the state after the step, as `step` gives it; B (..., n, m), the change of the state at the step's end
        per W more at each zone's air node, or (..., m, m) of the zones' air temperatures with air_rows): the step
        is affine in q_air, and one more W at a zone's air node changes its airflow term and what its inside films
        take (they settle with the air's balance, gains.py), which B holds; a zone's W changing another zone's
        films or airflow (through a massless partition) is left out."""
        args = (t, x, t_out, t_ground, ghi, dni, dhi)
        more = (0.0 if q_air is None else np.asarray(q_air, dtype=float)) + np.ones(self.m)
        shifted = self.vector(*args, more, activity, occupants, internal_gains, people)[..., self._heat].copy()
        z = self.vector(*args, q_air, activity, occupants, internal_gains, people)
        change = self._heat_rows(air_rows) * (shifted - z[..., self._heat])[..., None, :]
        per_zone = (self._heat_owner().T @ change.reshape(-1, change.shape[-1]).T).T
        return self._product(z, None), np.asarray(per_zone).reshape(change.shape[:-1] + (self.m,))

    def _heat_owner(self) -> sparse.csr_matrix:
        """The zone of each of z's air and film entries, a one-hot map (films facing outdoors: no zone)."""
        if self._owner is None:
            films = [] if self._gains is None else self._gains.film_owner
            owner = np.concatenate([np.arange(self.m), films]).astype(int)
            at = np.flatnonzero(owner >= 0)
            self._owner = sparse.csr_matrix((np.ones(len(at)), (at, owner[at])), shape=(len(owner), self.m))
        return self._owner

    def _heat_rows(self, air_rows: bool) -> np.ndarray:
        """F's rows (the zones' air only, or all) over z's air and film blocks, formed on first use."""
        if air_rows not in self._heat_F:
            self._heat_F[air_rows] = np.ascontiguousarray(self.F[:self.m if air_rows else self.n, self._heat])
        return self._heat_F[air_rows]

    @property
    def response_rows(self) -> np.ndarray:
        """(m, m + films): F's zone-air rows over z's air and film blocks (degC at the step's end per W there)."""
        return self._heat_rows(True)


class ModalStep(Step):
    """The same step for any dt from the model's modes (`discretize.Modes`), with the ramp: a new size costs n
    exponentials, no matrix; the product runs in modal coordinates, V (e a + p b + r c) with a = V^-1 x,
    b = W z_inputs, c = W dz (W = V^-1 times z's input columns of the continuous B)."""

    def __init__(self, model, modes: Modes, dt: float):
        self._init_layout(model, dt)
        self._V, self._V_inv, self._W = modes.V, modes.V_inv, model.modal_inputs()
        self._e, self._p, self._r = np.exp(modes.lam * self.dt), phi(modes.lam, self.dt), ramp_phi(modes.lam, self.dt)

    @property
    def F(self) -> np.ndarray:
        """F of this step (formed on demand: the step itself does not need it)."""
        return np.hstack([(self._V * self._e) @ self._V_inv, (self._V * self._p) @ self._W])

    def _product(self, z: np.ndarray, out: np.ndarray | None) -> np.ndarray:
        y = self._e * (z[..., :self.n] @ self._V_inv.T) + self._p * (z[..., self.n:] @ self._W.T)
        return _into(y @ self._V.T, out)

    def _ramp(self, dz: np.ndarray) -> np.ndarray:
        return (self._r * (self._W @ dz)) @ self._V.T


def _into(value: np.ndarray, out: np.ndarray | None) -> np.ndarray:
    """value, written into out where given (out may be the step's own x)."""
    if out is None:
        return value
    out[...] = value
    return out


def _column(value):
    """A per-copy value as a column (N, 1) to scale rows; a scalar stays a scalar."""
    return value[:, None] if np.ndim(value) else value
