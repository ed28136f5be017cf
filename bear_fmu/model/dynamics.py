"""The BEAR building model stepped in discrete time: one building, or many copies in one array operation.

x[k+1] = A_d x[k] + B_d u[k], u = [T_out, T_ground, ghi, Q_1..Q_M], where the occupant heat enters Q
explicitly except the nominal occupants' term linear in the mean temperature, which lives in A (as BEAR).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .building import BuildingSpec
from .discretize import DiscreteStateSpace, zoh
from .envelope import ENVELOPE_KEY, SCHEDULES_KEY, SOLAR_KEY, EnvelopeModel, build_envelope_model
from .gains import EnvelopeGains, Schedules, SolarGeometry
from .network import RCNetwork, build_network
from .occupancy import LINEAR_T, sensible_heat, sensible_heat_nonlinear
from .settings import ModelSettings
from .statespace import N_WEATHER_INPUTS, StateSpace, build_statespace


@dataclass
class BuildingModel:
    """A building's RC model under given settings, with its discretisations cached per step size."""

    building: BuildingSpec
    settings: ModelSettings = field(default_factory=ModelSettings)
    time_zone: float | None = None
    network: RCNetwork = field(init=False)
    ss: StateSpace = field(init=False)
    envelope: EnvelopeModel | None = field(init=False, default=None, repr=False)
    _discrete: dict[float, DiscreteStateSpace] = field(init=False, default_factory=dict, repr=False)
    _gains: EnvelopeGains | None = field(init=False, default=None, repr=False)
    _spread: np.ndarray | None = field(init=False, default=None, repr=False)

    def __post_init__(self) -> None:
        self.settings = self.settings.resolved(ENVELOPE_KEY in self.building.extra)
        if self.settings.physics == "envelope":
            self._init_envelope()
        else:
            self.network = build_network(self.building, self.settings)
            self.ss = build_statespace(self.network, self.settings, self.time_zone)
        m = self.n_zones
        self.full_occ = self.settings.per_zone("full_occ", m, 0.0)
        self.ac_map = self.settings.per_zone("ac_map", m, 1.0)

    def _init_envelope(self) -> None:
        """The envelope physics: network, state space and gains from the spec's extra data."""
        extra = self.building.extra
        schedules = Schedules.from_dict(extra[SCHEDULES_KEY]) if SCHEDULES_KEY in extra else None
        solar = SolarGeometry.from_dict(extra[SOLAR_KEY]) if SOLAR_KEY in extra else None
        self.envelope = build_envelope_model(self.building, self.settings,
                                             None if schedules is None else schedules.infiltration_mean())
        self.network = self.envelope.network
        self.ss = self.envelope.ss
        self._gains = EnvelopeGains(self.envelope, self.network.zone_names, schedules, solar)

    def node_heat(self, t: float, x: np.ndarray, t_out: float, t_ground: float, ghi: float, dni: float = 0.0,
                  dhi: float = 0.0, q_air: np.ndarray | None = None, internal_gains: bool = True,
                  people: bool = True, out: np.ndarray | None = None) -> np.ndarray:
        """Heat per state node in W for the step starting at t s (since 1 January 00:00) from state x (degC).

        Weather in degC and W/m2; q_air: heat per zone air node (HVAC, other gains, W). Envelope physics adds
        the spec's scheduled lights/equipment (internal_gains) and occupants (people), infiltration and solar;
        the other physics return q_air alone (their solar and occupants enter through `Stepper.step`).
        Batched: x (N, n) with t and the weather scalars or (N,) and q_air (N, zones) give (N, n), as
        `BatchStepper.step` takes Q.
        """
        if self._gains is not None:
            return self._gains.node_heat(t, x, t_out, t_ground, ghi, dni, dhi, q_air, internal_gains, people, out)
        q = np.zeros(np.shape(x)) if out is None else out
        q[...] = 0.0
        if q_air is not None:
            q_air = np.asarray(q_air, dtype=float)
            q[..., : q_air.shape[-1]] = q_air
        return q

    def zone_spread(self) -> np.ndarray:
        """(states, zones): each state's temperature per degree of each zone's air at conduction equilibrium.

        With every air node held and no heat to outdoors or the ground, a mass node settles at the
        conduction-weighted mean of the air nodes it is joined to: its zone's temperature, or the steady
        profile between the two zones of an inter-zone element. Without mass nodes, the identity.
        """
        if self._spread is None:
            m = self.n_zones
            if self.envelope is None:
                self._spread = np.eye(m)
            else:
                net = self.envelope.net
                g = net.G - np.diag(net.b_out + net.b_ground)  # the network's internal conductances only
                self._spread = np.vstack([np.eye(m), -np.linalg.solve(g[m:, m:], g[m:, :m])])
        return self._spread

    def state_from_zones(self, t_zones: np.ndarray | float) -> np.ndarray:
        """The full state (degC) from zone air temperatures, mass nodes at conduction equilibrium with them."""
        t = np.broadcast_to(np.asarray(t_zones, dtype=float), (self.n_zones,))
        return self.zone_spread() @ t

    @property
    def gains(self) -> EnvelopeGains | None:
        """The envelope physics' gains (schedules, occupants, airflows, solar); None under the other physics."""
        return self._gains

    @property
    def n_zones(self) -> int:
        """Number of zones."""
        return self.network.n_zones

    @property
    def n_states(self) -> int:
        """Number of states (zone air temperatures first)."""
        return self.ss.n_states

    @property
    def zone_names(self) -> list[str]:
        """Zone names in state order."""
        return self.network.zone_names

    def discrete(self, dt: float | None = None) -> DiscreteStateSpace:
        """The exact discretisation for a step of dt seconds (default: settings.dt), cached."""
        dt = float(self.settings.dt if dt is None else dt)
        if dt not in self._discrete:
            self._discrete[dt] = zoh(self.ss, dt)
        return self._discrete[dt]

    def stepper(self, dt: float | None = None) -> "Stepper":
        """A fast single-building stepper for step dt."""
        return Stepper(self, self.discrete(dt))

    def batch_stepper(self, n: int, dt: float | None = None) -> "BatchStepper":
        """A stepper advancing n copies of this building in one array operation."""
        return BatchStepper(self, self.discrete(dt), n)

    def occupant_heat(self, x: np.ndarray, activity: float, occupants: np.ndarray | None = None) -> np.ndarray:
        """Per-zone occupant sensible heat in W at state x (BEAR: the mean zone temperature)."""
        n = self.full_occ if occupants is None else np.asarray(occupants, dtype=float)
        return n * sensible_heat(activity, float(np.mean(x[: self.n_zones])))


def _transition(model: BuildingModel, d: DiscreteStateSpace, heat_map: np.ndarray | None = None) -> np.ndarray:
    """F with x' = F z, z = [x, T_out, T_ground, ghi, q_nl, h], h the heat per state node (heat_map None) or
    the heat vector that heat_map takes to it: the steppers' one matrix.

    The nominal occupants' nonlinear heat enters as one column: B_heat @ n_nom per W/person.
    """
    b_heat = d.B_d[:, N_WEATHER_INPUTS:]
    return np.hstack([d.A_d, d.B_d[:, :N_WEATHER_INPUTS], (b_heat[:, :model.n_zones] @ model.full_occ)[:, None],
                      b_heat if heat_map is None else b_heat @ heat_map])


class Stepper:
    """Steps one building: x' = F z with z = [x, T_out, T_ground, ghi, q_nl, Q], buffers preallocated.

    Q holds one heat flow per state node in W (zone air nodes first); a shorter q fills the first nodes.
    `advance` adds the model's own gains (the envelope physics' schedules, airflows and solar) in the same step.
    """

    def __init__(self, model: BuildingModel, d: DiscreteStateSpace):
        n, m = model.n_states, model.n_zones
        self.n, self.m, self.dt = n, m, d.dt
        self.full_occ = model.full_occ
        self.F = _transition(model, d)
        self._z = np.zeros(self.F.shape[1])
        # Views made once: slicing in the step would create view objects at every call.
        self._x = self._z[:n]
        self._air = self._z[:m]
        self._heat = self._z[n + 4:]
        self._heat_air = self._heat[:m]
        self._occ = np.zeros(m)
        self._inv_m = 1.0 / m
        self._gains = model._gains
        if self._gains is not None:
            # The envelope's step takes its sources, air-node heat and films, not a heat flow per node:
            # x' = F_g [x, T_out, T_ground, ghi, q_nl, sources, q_air, films], B_heat @ heat_map folded into F_g.
            g = self._gains
            self._F_g = _transition(model, d, g.heat_map)
            self._z_g = np.zeros(g.size)
            self._x_g, self._air_g, self._heat_air_g = self._z_g[:n], self._z_g[:m], self._z_g[g.air]

    def _occupant_heat(self, z: np.ndarray, heat_air: np.ndarray, activity: float, t_mean: float,
                       occupants: np.ndarray | None) -> None:
        """Write the occupants' heat into z: the nominal occupants' column, or these occupants' heat per zone."""
        q_nl = sensible_heat_nonlinear(activity, t_mean)
        if occupants is None:
            z[self.n + 3] = q_nl
            return
        # Occupant heat beyond the nominal: n q_nl + (n - n_nom) c4 Tm, without temporaries.
        z[self.n + 3] = 0.0
        occ = self._occ
        np.subtract(occupants, self.full_occ, out=occ)
        occ *= LINEAR_T * t_mean
        heat_air += occ
        np.multiply(occupants, q_nl, out=occ)
        heat_air += occ

    def _load(self, z: np.ndarray, z_x: np.ndarray, z_air: np.ndarray, x: np.ndarray, t_out: float,
              t_ground: float, ghi: float) -> float:
        """Put the state and weather into step vector z (z_x, z_air: its state and air views); the mean air
        temperature."""
        z_x[:] = x
        n = self.n
        z[n] = t_out
        z[n + 1] = t_ground
        z[n + 2] = ghi
        return float(z_air.sum()) * self._inv_m

    def step(self, x: np.ndarray, t_out: float, t_ground: float, ghi: float, q: np.ndarray | None = None,
             activity: float = 120.0, occupants: np.ndarray | None = None,
             out: np.ndarray | None = None) -> np.ndarray:
        """Next state after dt: weather in degC and W/m2, q heat per node in W, activity in W/person.

        occupants (people per zone) replaces the nominal full_occ for this step.
        """
        z, n = self._z, self.n
        t_mean = self._load(z, self._x, self._air, x, t_out, t_ground, ghi)
        heat = self._heat
        if q is None:
            heat.fill(0.0)
        elif len(q) == n:
            heat[:] = q
        else:
            heat.fill(0.0)
            heat[: len(q)] = q
        self._occupant_heat(z, self._heat_air, activity, t_mean, occupants)
        if out is None:
            return self.F @ z
        return np.dot(self.F, z, out=out)

    def advance(self, t: float, x: np.ndarray, t_out: float, t_ground: float, ghi: float, dni: float = 0.0,
                dhi: float = 0.0, q_air: np.ndarray | None = None, activity: float = 120.0,
                occupants: np.ndarray | None = None, internal_gains: bool = True, people: bool = True,
                out: np.ndarray | None = None) -> np.ndarray:
        """Next state after dt from the step starting at t s (since 1 January 00:00), with the model's own gains.

        The same as `step` with q = model.node_heat(t, x, ..., q_air, internal_gains, people) (q_air: heat per
        zone air node in W), in one matrix product under the envelope physics; the other physics take q_air.
        """
        g = self._gains
        if g is None:
            return self.step(x, t_out, t_ground, ghi, q_air, activity, occupants, out)
        z = self._z_g
        t_mean = self._load(z, self._x_g, self._air_g, x, t_out, t_ground, ghi)
        g.fill(z, t, dni, dhi, q_air, internal_gains, people)
        self._occupant_heat(z, self._heat_air_g, activity, t_mean, occupants)
        if out is None:
            return self._F_g @ z
        return np.dot(self._F_g, z, out=out)


class BatchStepper:
    """Steps N copies of one building at once: X (N, n) -> X' (N, n), inputs per copy."""

    def __init__(self, model: BuildingModel, d: DiscreteStateSpace, n_copies: int):
        if n_copies < 1:
            raise ValueError(f"a batch needs at least one building, got {n_copies}")
        n, m = model.n_states, model.n_zones
        self.n, self.m, self.N, self.dt = n, m, n_copies, d.dt
        self.FT = np.ascontiguousarray(_transition(model, d).T)
        self._Z = np.zeros((n_copies, self.FT.shape[0]))
        self._tm = np.zeros(n_copies)

    def step(self, X: np.ndarray, t_out: np.ndarray | float, t_ground: np.ndarray | float,
             ghi: np.ndarray | float, Q: np.ndarray | float = 0.0, activity: float = 120.0,
             out: np.ndarray | None = None) -> np.ndarray:
        """Next states of all copies: weather per copy (N,) or shared, Q (N, n) heat per node in W."""
        Z, n, m = self._Z, self.n, self.m
        Z[:, :n] = X
        tm = np.mean(Z[:, :m], axis=1, out=self._tm)
        Z[:, n] = t_out
        Z[:, n + 1] = t_ground
        Z[:, n + 2] = ghi
        Z[:, n + 3] = sensible_heat_nonlinear(activity, tm)
        Z[:, n + 4:] = Q
        if out is None:
            return Z @ self.FT
        return np.matmul(Z, self.FT, out=out)


def simulate(model: BuildingModel, x0: np.ndarray, t_out: np.ndarray, t_ground: np.ndarray, ghi: np.ndarray,
             q: np.ndarray | None = None, activity: np.ndarray | float = 120.0, dt: float | None = None, *,
             t0: float = 0.0, dni: np.ndarray | None = None, dhi: np.ndarray | None = None) -> np.ndarray:
    """States (K+1, n) over K steps of dt seconds from t0 (s since 1 January 00:00).

    Per-step weather in degC and W/m2 (dni, dhi: zero if not given), q (K, zones) heat on the zone air nodes
    in W (HVAC, other gains); the envelope physics adds its scheduled gains and solar through node_heat.
    """
    k = len(t_out)
    dt = float(model.settings.dt if dt is None else dt)
    stepper = model.stepper(dt)
    act = np.broadcast_to(np.asarray(activity, dtype=float), (k,))
    zero = np.zeros(k)
    dni = zero if dni is None else dni
    dhi = zero if dhi is None else dhi
    heat = np.zeros((k, model.n_zones)) if q is None else np.broadcast_to(q, (k, model.n_zones))
    x = np.empty((k + 1, model.n_states))
    x[0] = x0
    for i in range(k):
        stepper.advance(t0 + i * dt, x[i], t_out[i], t_ground[i], ghi[i], dni[i], dhi[i], heat[i], act[i],
                        out=x[i + 1])
    return x
