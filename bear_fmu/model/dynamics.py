"""The BEAR building model: its network, state space and gains, discretised per step size, and `simulate`.

x[k+1] = A_d x[k] + B_d u[k], u = [T_out, T_ground, ghi, Q_1..Q_M], where the occupant heat enters Q
explicitly except the nominal occupants' term linear in the mean temperature, which lives in A (as BEAR);
`stepper(dt)` gives the one step (`step.Step`) that takes it from step to step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .building import BuildingSpec
from .discretize import DiscreteStateSpace, Modes, modes, zoh
from .discretize import ramp as ramp_inputs
from .envelope import ENVELOPE_KEY, SCHEDULES_KEY, SOLAR_KEY, EnvelopeModel, build_envelope_model
from .gains import EnvelopeGains, Schedules, SolarGeometry
from .network import RCNetwork, build_network
from .occupancy import sensible_heat
from .settings import ModelSettings
from .statespace import StateSpace, build_statespace
from .step import ModalStep, Step, input_columns
from .stepvector import StepLayout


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
    _modes: tuple[Modes | None] | None = field(init=False, default=None, repr=False)
    _modal_inputs: np.ndarray | None = field(init=False, default=None, repr=False)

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
                  people: bool = True, out: np.ndarray | None = None, later: float = 0.0) -> np.ndarray:
        """Heat per state node in W for the step starting at t s (since 1 January 00:00) from state x (degC).

        Weather in degC and W/m2; q_air: heat per zone air node (HVAC, other gains, W). Envelope physics adds
        the spec's scheduled lights/equipment (internal_gains) and occupants (people), infiltration and solar;
        the other physics return q_air alone (their solar and occupants enter through `Step.step`).
        Batched: x (N, n) with t and the weather scalars or (N,) and q_air (N, zones) give (N, n). later (s): at
        a first-order hold's end within t's hour (`Step.vector`).
        """
        if self._gains is not None:
            return self._gains.node_heat(t, x, t_out, t_ground, ghi, dni, dhi, q_air, internal_gains, people, out,
                                         later)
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

    def discrete(self, dt: float | None = None, ramp: bool = False) -> DiscreteStateSpace:
        """The exact discretisation for a step of dt seconds (default: settings.dt), from A's modes where it
        has them (`discretize.zoh`), cached; ramp: with the first-order hold's B_ramp too."""
        dt = float(self.settings.dt if dt is None else dt)
        d = self._discrete.get(dt)
        if d is None:
            d = self._discrete[dt] = zoh(self.ss, dt, self.modes)
        if ramp and d.B_ramp is None:
            d = self._discrete[dt] = DiscreteStateSpace(d.A_d, d.B_d, d.dt, ramp_inputs(self.ss, dt, self.modes))
        return d

    @property
    def modes(self) -> Modes | None:
        """A's modes (`discretize.modes`), computed once; None where A has none usable."""
        if self._modes is None:
            capacity = self.envelope.net.c if self.envelope is not None else self.network.c
            self._modes = (modes(self.ss, capacity),)
        return self._modes[0]

    def modal_inputs(self) -> np.ndarray:
        """V^-1 times z's input columns of the continuous B (`step.input_columns`), computed once."""
        if self._modal_inputs is None:
            self._modal_inputs = self.modes.V_inv @ input_columns(self, self.ss.B)
        return self._modal_inputs

    def stepper(self, dt: float | None = None, ramp: bool = False) -> Step:
        """The one step (`step.Step`, one building or a batch) over dt seconds (default: settings.dt); ramp:
        able to ramp the weather over the step (`Step.step`'s `end`)."""
        return Step(self, self.discrete(dt, ramp))

    def any_stepper(self, dt: float) -> Step:
        """A step of any size at the cost of n exponentials (`step.ModalStep`, with the ramp) where A has modes,
        else `stepper(dt, ramp=True)`."""
        if self.modes is None:
            return self.stepper(dt, ramp=True)
        return ModalStep(self, self.modes, dt)

    @property
    def layout(self) -> StepLayout:
        """The layout of the step vector z (`stepvector.StepLayout`)."""
        if self._gains is not None:
            return self._gains.layout
        return StepLayout(n_states=self.n_states, n_zones=self.n_zones)

    def occupant_heat(self, x: np.ndarray, activity: float, occupants: np.ndarray | None = None) -> np.ndarray:
        """Per-zone occupant sensible heat in W at state x (BEAR: the mean zone temperature)."""
        n = self.full_occ if occupants is None else np.asarray(occupants, dtype=float)
        return n * sensible_heat(activity, float(np.mean(x[: self.n_zones])))


def simulate(model: BuildingModel, x0: np.ndarray, t_out: np.ndarray, t_ground: np.ndarray, ghi: np.ndarray,
             q: np.ndarray | None = None, activity: np.ndarray | float = 120.0, dt: float | None = None, *,
             t0: float = 0.0, dni: np.ndarray | None = None, dhi: np.ndarray | None = None,
             step: Step | None = None) -> np.ndarray:
    """States (K+1, n) over K steps of dt seconds from t0 (s since 1 January 00:00).

    Per-step weather in degC and W/m2 (dni, dhi: zero if not given), q (K, zones) heat on the zone air nodes
    in W (HVAC, other gains); the envelope physics adds its scheduled gains and solar through node_heat.
    step: the step to take (its dt wins; default model.stepper(dt), e.g. bear_fmu.native's C step instead).
    """
    k = len(t_out)
    dt = float(model.settings.dt if dt is None else dt)
    step = model.stepper(dt) if step is None else step
    dt = step.dt
    act = np.broadcast_to(np.asarray(activity, dtype=float), (k,))
    zero = np.zeros(k)
    dni = zero if dni is None else dni
    dhi = zero if dhi is None else dhi
    heat = np.zeros((k, model.n_zones)) if q is None else np.broadcast_to(q, (k, model.n_zones))
    x = np.empty((k + 1, model.n_states))
    x[0] = x0
    for i in range(k):
        step.step(t0 + i * dt, x[i], t_out[i], t_ground[i], ghi[i], dni[i], dhi[i], heat[i], act[i], out=x[i + 1])
    return x
