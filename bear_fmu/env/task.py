"""What a building environment is made of, shared by the single and the vector env.

A task is a building model with its weather made into per-step inputs (`Forcing`), BEAR's observation layout
with its bounds, the action space and the reward. Both environments read everything they need from it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from gymnasium import spaces

from ..model import BuildingModel, ModelSettings
from ..model.gains import KELVIN
from ..model.occupancy import sensible_heat, sensible_heat_nonlinear
from ..model.statespace import N_WEATHER_INPUTS
from ..native import stepper
from ..simulation import YEAR_START
from ..weather import Weather, bear_inputs, read_epw, resample_hourly, resolve_weather
from .config import EnvConfig, WeatherSource
from .rewards import L2Reward, RewardFunction, Transition


DISCRETE_LEVELS = 200  # BEAR's MultiDiscrete: 200 levels a zone, command = level / 100 - 1
_DAY_S = 86400.0
_YEAR_DAYS = 365.0
_BOUND_PAD = 1e-6  # K (relative to 1 + |bound|): room for round-off at an asymptotically reached bound
ENVELOPE_BOUND_MARGIN = 10.0  # K beyond the extreme runs of `envelope_state_bounds` (they bound by example)


@dataclass(frozen=True, eq=False)
class Forcing:
    """Exogenous inputs at each step t = 0, dt, 2 dt, ... of one weather year (BEAR's grid), equal lengths.

    t_out, t_ground in degC; ghi, dni, dhi in W/m2; activity in W/person; ghi_max: the file's hourly maximum
    GHI (W/m2, BEAR's normaliser); time_zone: the file's, in h; name: its location.
    """

    dt: float
    t_out: np.ndarray
    t_ground: np.ndarray
    ghi: np.ndarray
    dni: np.ndarray
    dhi: np.ndarray
    activity: np.ndarray
    ghi_max: float
    time_zone: float
    name: str

    @classmethod
    def from_weather(cls, weather: Weather, dt: float, ground12: Sequence[float] | None = None,
                     activity: float | Sequence[float] | np.ndarray = 120.0) -> "Forcing":
        """BEAR's resampling of a weather file at step dt; activity a constant or one value a step (W/person)."""
        series = bear_inputs(weather, dt, ground12)
        n = len(series["T_out"])
        act = np.asarray(activity, dtype=float)
        if act.ndim == 1 and act.shape != (n,):
            raise ValueError(f"an activity schedule needs one value a step ({n} at dt={dt:g} s), got {act.shape[0]}")
        if not np.all(np.isfinite(act)) or np.any(act < 0):
            raise ValueError("activity must be finite and non-negative (W/person)")
        return cls(dt=float(dt), t_out=series["T_out"], t_ground=series["T_ground"], ghi=series["ghi"],
                   dni=resample_hourly(weather.data["dni"].to_numpy(), dt),
                   dhi=resample_hourly(weather.data["dhi"].to_numpy(), dt),
                   activity=np.broadcast_to(act, (n,)).copy(), ghi_max=float(series["ghi_max"]),
                   time_zone=weather.time_zone, name=weather.location)

    def __len__(self) -> int:
        """Number of steps in the series."""
        return len(self.t_out)

    def weather(self, names: Sequence[str]) -> np.ndarray:
        """(steps, len(names)) series of the model's weather inputs by name ("T_out", "T_ground", "ghi")."""
        series = {"T_out": self.t_out, "T_ground": self.t_ground, "ghi": self.ghi, "dni": self.dni, "dhi": self.dhi}
        return np.column_stack([series[name] for name in names])

    def rows(self) -> list[tuple[float, float, float, float, float, float]]:
        """(t_out, t_ground, ghi, dni, dhi, activity) per step as Python floats: the cheapest per-step lookup."""
        return list(zip(*(a.tolist() for a in (self.t_out, self.t_ground, self.ghi, self.dni, self.dhi,
                                               self.activity))))


@dataclass(frozen=True)
class ObservationLayout:
    """Where each quantity sits: BEAR's [T_1..T_M, T_out, ghi x M, T_ground, Q_occ x M], then the options.

    forecast: the next N steps of T_out, then the next N of ghi; time_features: sin and cos of the hour of
    day, then of the day of the year.
    """

    n_zones: int
    forecast: int = 0
    time_features: bool = False

    @property
    def zones(self) -> slice:
        """Zone temperatures."""
        return slice(0, self.n_zones)

    @property
    def t_out(self) -> int:
        """Outdoor temperature."""
        return self.n_zones

    @property
    def ghi(self) -> slice:
        """GHI, repeated once a zone (BEAR's layout)."""
        return slice(self.n_zones + 1, 2 * self.n_zones + 1)

    @property
    def t_ground(self) -> int:
        """Ground temperature."""
        return 2 * self.n_zones + 1

    @property
    def occupants(self) -> slice:
        """Occupant heat, one value a zone."""
        return slice(2 * self.n_zones + 2, 3 * self.n_zones + 2)

    @property
    def forecast_t_out(self) -> slice:
        """Outdoor temperature of the next `forecast` steps."""
        start = 3 * self.n_zones + 2
        return slice(start, start + self.forecast)

    @property
    def forecast_ghi(self) -> slice:
        """GHI of the next `forecast` steps."""
        start = 3 * self.n_zones + 2 + self.forecast
        return slice(start, start + self.forecast)

    @property
    def time(self) -> slice:
        """sin, cos of the hour of day; sin, cos of the day of the year (empty without time features)."""
        start = 3 * self.n_zones + 2 + 2 * self.forecast
        return slice(start, start + (4 if self.time_features else 0))

    @property
    def size(self) -> int:
        """Length of an observation."""
        return self.time.stop

    def names(self, zone_names: Sequence[str]) -> list[str]:
        """A name for each entry, e.g. "T[CORE_BOTTOM]", "T_out", "ghi[...]", "T_out[+1]", "hour_sin"."""
        names = [f"T[{z}]" for z in zone_names] + ["T_out"] + [f"ghi[{z}]" for z in zone_names] + ["T_ground"]
        names += [f"Q_occ[{z}]" for z in zone_names]
        names += [f"T_out[+{i}]" for i in range(1, self.forecast + 1)]
        names += [f"ghi[+{i}]" for i in range(1, self.forecast + 1)]
        if self.time_features:
            names += ["hour_sin", "hour_cos", "day_sin", "day_cos"]
        return names

    def exogenous_table(self, forcing: Forcing, ghi_scale: float) -> np.ndarray:
        """(steps, size) observations with the weather and time of each step filled, zones and occupants zero.

        Forecasts beyond the end of the series repeat its last value.
        """
        n = len(forcing)
        ghi = forcing.ghi * ghi_scale
        table = np.zeros((n, self.size))
        table[:, self.t_out] = forcing.t_out
        table[:, self.ghi] = ghi[:, None]
        table[:, self.t_ground] = forcing.t_ground
        if self.forecast:
            ahead = np.minimum(np.arange(n)[:, None] + np.arange(1, self.forecast + 1), n - 1)
            table[:, self.forecast_t_out] = forcing.t_out[ahead]
            table[:, self.forecast_ghi] = ghi[ahead]
        if self.time_features:
            t = np.arange(n) * forcing.dt
            hour = 2 * np.pi * (t % _DAY_S) / _DAY_S
            day = 2 * np.pi * (t / _DAY_S % _YEAR_DAYS) / _YEAR_DAYS
            table[:, self.time] = np.column_stack([np.sin(hour), np.cos(hour), np.sin(day), np.cos(day)])
        return table


def _norms(x: np.ndarray) -> float | np.ndarray:
    """||x||_2 of a vector, or of each row of a batch."""
    return math.sqrt(x @ x) if x.ndim == 1 else np.sqrt(np.einsum("ij,ij->i", x, x))


def _quadratic_range(f: Callable[[Any, Any], Any], m: np.ndarray, t_lo: float, t_hi: float) -> tuple[float, float]:
    """Min and max of f(m, T) over the activities m and T in [t_lo, t_hi], f quadratic in T."""
    c, p, q = f(m, 0.0), f(m, 1.0), f(m, -1.0)
    a, b = (p + q) / 2 - c, (p - q) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.where(a != 0, -b / (2 * a), t_lo)
    vertex = np.clip(vertex, t_lo, t_hi)
    values = np.concatenate([f(m, t_lo), f(m, t_hi), f(m, vertex)])
    return float(values.min()), float(values.max())


def state_bounds(model: BuildingModel, forcing: Forcing, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A box of states (degC) the model does not leave from x0 under this forcing and any HVAC command.

    The RC model is cooperative (A_d >= 0) and stable, so the box between the steady states of the lowest and
    the highest inputs is invariant; the occupants' nonlinear heat is bounded over the box, to a fixed point.
    A model that is not cooperative and stable gets infinite bounds.
    """
    d = model.discrete(forcing.dt)
    n, m = model.n_states, model.n_zones
    inf = np.full(n, np.inf)
    if d.A_d.min() < -1e-12 or np.max(np.abs(np.linalg.eigvals(d.A_d))) >= 1.0:
        return -inf, inf
    gain = np.linalg.inv(np.eye(n) - d.A_d)  # steady state per unit input, >= 0
    b_weather, b_heat = d.B_d[:, :N_WEATHER_INPUTS], d.B_d[:, N_WEATHER_INPUTS:N_WEATHER_INPUTS + m]
    weather = forcing.weather(model.ss.input_names[:N_WEATHER_INPUTS])
    w_lo, w_hi = weather.min(axis=0), weather.max(axis=0)
    hvac = np.abs(b_heat) @ (model.ac_map * model.settings.max_power)
    pos, neg = np.maximum(b_weather, 0), np.minimum(b_weather, 0)
    base_hi = pos @ w_hi + neg @ w_lo + hvac
    base_lo = pos @ w_lo + neg @ w_hi - hvac
    b_occ = b_heat @ model.full_occ
    activities = np.unique(forcing.activity)
    q_lo = q_hi = 0.0
    # The occupant polynomial falls like -T^2: with many people and a wide box the iteration runs away
    # (the model itself may then have no bound), which leaves the bounds infinite.
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(50):
            occ_hi = np.maximum(b_occ, 0) * q_hi + np.minimum(b_occ, 0) * q_lo
            occ_lo = np.maximum(b_occ, 0) * q_lo + np.minimum(b_occ, 0) * q_hi
            lo = np.minimum(gain @ (base_lo + occ_lo), x0)
            hi = np.maximum(gain @ (base_hi + occ_hi), x0)
            if not b_occ.any():
                return lo, hi
            new = _quadratic_range(sensible_heat_nonlinear, activities, lo[:m].mean(), hi[:m].mean())
            if not np.all(np.isfinite(new)):
                break
            if np.allclose(new, (q_lo, q_hi), rtol=1e-12, atol=1e-12):
                return lo, hi
            q_lo, q_hi = new
    return -inf, inf


def envelope_state_bounds(task: "BuildingTask") -> tuple[np.ndarray, np.ndarray]:
    """A box of states (degC) for the envelope physics: a year at full heating and one at full cooling from
    x0, widened by ENVELOPE_BOUND_MARGIN.

    Its state-dependent gains (occupants, airflows) leave no invariant box as simple as `state_bounds`'s:
    this one is empirical, the extreme commands giving the extreme temperatures of a near-monotone network.
    Where the full power of a small zone drives a run beyond what the physics can take (a closet's 8 kW of
    cooling takes it below absolute zero, where the long-wave exchange and the films run away or their roots
    turn NaN), the run's side of the box is infinite: the lows for the cooling run, the highs for the heating
    run.
    """
    step = stepper(task.model, task.settings.dt)
    x = np.tile(task.x0, (2, 1))
    q_air = np.stack([task.q_scale, -task.q_scale])
    lo, hi = x[0].copy(), x[0].copy()
    broken = np.zeros(2, dtype=bool)
    with np.errstate(invalid="ignore", over="ignore"):  # a broken run goes on as NaN until both are
        for k, (t_out, t_ground, ghi, dni, dhi, activity) in enumerate(task.rows):
            step.step(task.times[k], x, t_out, t_ground, ghi, dni, dhi, q_air, activity, out=x)
            broken |= ~(x >= -KELVIN).all(axis=1)  # NaN or below absolute zero
            if broken.all():
                break
            finite = x[~broken]
            np.minimum(lo, finite.min(axis=0), out=lo)
            np.maximum(hi, finite.max(axis=0), out=hi)
    if broken[0]:
        hi[:] = np.inf
    if broken[1]:
        lo[:] = -np.inf
    return lo - ENVELOPE_BOUND_MARGIN, hi + ENVELOPE_BOUND_MARGIN


def _pad(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds widened a little for round-off."""
    return lo - _BOUND_PAD * (1 + np.abs(lo)), hi + _BOUND_PAD * (1 + np.abs(hi))


def start_index(start: str, dt: float) -> int:
    """Step index of a start "MM-DD" or "MM-DD HH:MM" in a non-leap year (BEAR's t = 0 is 1 January 00:00)."""
    try:
        when = pd.Timestamp(f"{YEAR_START.year}-{start}")
    except ValueError as exc:
        raise ValueError(f"start must be a date 'MM-DD' or 'MM-DD HH:MM', got {start!r}") from exc
    seconds = (when - YEAR_START).total_seconds()
    index = seconds / dt
    if abs(index - round(index)) > 1e-9:
        raise ValueError(f"start {start!r} is not on the {dt:g} s step grid")
    return int(round(index))


@dataclass(frozen=True)
class EpisodeWindow:
    """The steps of the weather series an episode covers: from `first`, `steps` of them, or a random day.

    The series has `n_series` samples at step dt (s); a step k uses sample k, so at most n_series - 1
    steps (as BEAR).
    """

    first: int
    steps: int
    random_start: bool
    dt: float
    n_series: int

    @classmethod
    def make(cls, n_series: int, dt: float, start: str, days: float | None, random_start: bool) -> "EpisodeWindow":
        """From a start date and a length in days (None: to the end of the series)."""
        first = start_index(start, dt)
        last = n_series - 1
        if not 0 <= first < last:
            raise ValueError(f"start {start!r} (step {first}) is outside the weather's {last} steps of {dt:g} s")
        if days is None:
            if random_start:
                raise ValueError("random_start needs an episode length: pass episode_days")
            steps = last - first
        else:
            if not (math.isfinite(days) and days > 0):
                raise ValueError(f"episode_days must be a positive number, got {days!r}")
            steps = int(round(days * _DAY_S / dt))
            if steps < 1:
                raise ValueError(f"episode_days={days} is shorter than one step of {dt:g} s")
            if (0 if random_start else first) + steps > last:
                raise ValueError(f"an episode of {days} days from step {0 if random_start else first} runs past "
                                 f"the weather's {last} steps of {dt:g} s")
        return cls(first, steps, random_start, float(dt), n_series)

    def start(self, rng: np.random.Generator, start: str | None = None) -> int:
        """First step of a new episode: `start` if given, a random whole day if random_start, else `first`."""
        if start is not None:
            first = start_index(start, self.dt)
            if first + self.steps > self.n_series - 1:
                raise ValueError(f"an episode of {self.steps} steps from {start!r} does not fit the weather")
            return first
        if self.random_start:
            per_day = max(1, int(round(_DAY_S / self.dt)))
            days = (self.n_series - 1 - self.steps) // per_day
            return int(rng.integers(0, days + 1)) * per_day
        return self.first


def load_weather(weather: WeatherSource) -> Weather:
    """A Weather as given, or read from a climate name, bundled city or EPW path."""
    if isinstance(weather, Weather):
        return weather
    return read_epw(resolve_weather(weather).path)


def make_reward(reward: str | RewardFunction, beta: float | None, settings: ModelSettings,
                classic: bool) -> RewardFunction:
    """The reward: "l2" with beta (the paper's form), else from reward_gamma (times 24 in classic), or a callable."""
    if callable(reward):
        if beta is not None:
            raise ValueError("beta weights the built-in L2 reward; a custom reward takes its own weights")
        return reward
    if reward != "l2":
        raise ValueError(f"reward must be 'l2' or a callable Transition -> reward, got {reward!r}")
    if beta is not None:
        return L2Reward.paper(beta)
    gamma = settings.reward_gamma
    return L2Reward.bear(gamma) if classic else L2Reward(*gamma)


class BuildingTask:
    """A building model, its per-step inputs, observation layout and bounds, action space and reward."""

    def __init__(self, config: EnvConfig):
        from ..energyplus.envelope import load_for_physics
        from ..energyplus.ground import resolve_ground

        self.config = config = config.single()
        classic, forecast, time_features = config.classic, config.forecast, config.time_features
        action_type, activity, warmup_days = config.action_type, config.activity, config.warmup_days
        self.classic = bool(classic)
        self.weather = load_weather(config.weather)
        self.ground12 = tuple(resolve_ground(config.building, self.weather, config.ground12)[0])
        self.spec, self.settings = load_for_physics(config.building, self.weather.path, config.settings,
                                                    ground12=list(self.ground12))
        self.envelope = self.settings.physics == "envelope"
        self.model = BuildingModel(self.spec, self.settings, time_zone=self.weather.time_zone)
        if not (isinstance(warmup_days, (int, np.integer)) and warmup_days >= 0):
            raise ValueError(f"warmup_days must be a non-negative number of days, got {warmup_days!r}")
        if self.envelope:
            # The schedules carry the occupants and their activity; BEAR's nominal ones would count twice.
            if np.any(self.model.full_occ) or activity is not None:
                raise ValueError("the envelope physics takes its occupants and activity from the building's "
                                 "schedules: full_occ and activity do not apply")
        elif warmup_days:
            raise ValueError(f"warmup_days warms envelope mass; {self.settings.physics!r} physics has none")
        self.warmup_days = int(warmup_days)
        self.forcing = Forcing.from_weather(self.weather, self.settings.dt, self.ground12,
                                            self.settings.activity if activity is None else activity)
        self.reward = make_reward(config.reward, config.beta, self.settings, self.classic)
        if action_type not in ("continuous", "discrete"):
            raise ValueError(f"action_type must be 'continuous' or 'discrete', got {action_type!r}")
        if not (isinstance(forecast, (int, np.integer)) and forecast >= 0):
            raise ValueError(f"forecast must be a non-negative number of steps, got {forecast!r}")
        self.discrete = action_type == "discrete"

        m = self.model.n_zones
        self.n_zones = m
        self._action_shape = (m,)
        self.ac_map = self.model.ac_map
        self.masked = not np.all(self.ac_map == 1.0)
        self.q_scale = self.ac_map * self.settings.max_power  # W per unit command
        # The comfort deviation in the infos is the RMS over the HVAC zones: error_norm times this.
        self.inv_sqrt_hvac = 1.0 / math.sqrt(max(int(np.count_nonzero(self.ac_map)), 1))
        self.target = self.settings.per_zone("target", m, 22.0)
        self.x0 = self.initial_state(self.target if config.T_start is None else config.T_start)

        self.layout = ObservationLayout(m, int(forecast), bool(time_features))
        self.observation_names = self.layout.names(self.model.zone_names)
        # Classic shows BEAR's normalised GHI and Q_occ_poly / 1000 (per person, without the linear term);
        # otherwise GHI in W/m2 and each zone's occupant sensible heat in W.
        self.ghi_scale = 1.0 / self.forcing.ghi_max if self.classic else 1.0
        self.occupant_heat = sensible_heat_nonlinear if self.classic else sensible_heat
        self.occupant_weights = np.full(m, 1e-3) if self.classic else self.model.full_occ.copy()
        self.occupied = bool(np.any(self.occupant_weights))  # without occupants the table's zeros stand
        self.mean_weights = np.full(m, 1.0 / m)
        self.table = self.layout.exogenous_table(self.forcing, self.ghi_scale)
        self.rows = self.forcing.rows()
        self.times = np.arange(len(self.forcing)) * self.settings.dt  # s since 1 January 00:00, per step
        if self.envelope:
            self.state_low, self.state_high = envelope_state_bounds(self)
        else:
            self.state_low, self.state_high = state_bounds(self.model, self.forcing, self.x0)
        self.observation_space = self._observation_space()
        if self.discrete:
            self.action_space: spaces.Space = spaces.MultiDiscrete(np.full(m, DISCRETE_LEVELS))
        else:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32)

    def people_heat(self, j: int | np.ndarray, T: np.ndarray) -> np.ndarray:
        """Scheduled occupants' sensible heat per zone (W) at step(s) j and zone air temperatures T (envelope),
        as the model's gains count it."""
        return self.model.gains.people_heat(self.times[j], T)

    def initial_state(self, T_start: float | Sequence[float] | np.ndarray) -> np.ndarray:
        """The state from zone temperatures (degC): a value for all zones or one a zone; mass nodes at
        conduction equilibrium with them (`BuildingModel.state_from_zones`)."""
        t = np.broadcast_to(np.asarray(T_start, dtype=float), (self.model.n_zones,))
        if not np.all(np.isfinite(t)):
            raise ValueError(f"T_start must be finite zone temperatures in degC, got {T_start!r}")
        return self.model.state_from_zones(t)

    def start_state(self, x0: np.ndarray, first: int) -> np.ndarray:
        """The state an episode starting at step `first` begins from: x0, after `warmup_days` of warm-up.

        Warm-up repeats the first day's inputs (as EnergyPlus does) with the zone air held at its start
        temperature (an ideal thermostat), so that only the envelope mass settles.
        """
        if not self.warmup_days:
            return x0
        m = self.n_zones
        step = stepper(self.model, self.settings.dt)
        per_day = max(1, int(round(_DAY_S / self.settings.dt)))
        x = x0.copy()
        for _ in range(self.warmup_days):
            for k in range(first, min(first + per_day, len(self.rows))):
                t_out, t_ground, ghi, dni, dhi, activity = self.rows[k]
                step.step(self.times[k], x, t_out, t_ground, ghi, dni, dhi, None, activity, out=x)
                x[:m] = x0[:m]
        return x

    def reset_state(self, T_start: float | Sequence[float] | np.ndarray | None = None) -> np.ndarray:
        """The start state of a reset: x0, or that of the T_start option; ValueError naming the first zone beyond
        the state bounds the observation space was made for (an observation must lie in its space)."""
        x0 = self.x0 if T_start is None else self.initial_state(T_start)
        beyond = np.flatnonzero((x0 < self.state_low) | (x0 > self.state_high))
        if beyond.size:
            k, m = int(beyond[0]), self.n_zones
            where = f"zone {self.model.zone_names[k]} (T_start[{k}])" if k < m else \
                f"state {k} (an envelope mass node its zones' T_start place)"
            raise ValueError(f"T_start puts {where} at {x0[k]:.4g} degC, outside [{self.state_low[k]:.4g}, "
                             f"{self.state_high[k]:.4g}] degC, the bounds the observation space was made for from "
                             "the environment's own T_start: give this T_start to the environment itself "
                             "(EnvConfig / BearEnv T_start=...), whose bounds then contain it")
        return x0

    def _observation_space(self) -> spaces.Box:
        """Bounds: zone states from `state_bounds`, occupant heat over them, weather and time from the table."""
        lay = self.layout
        low, high = self.table.min(axis=0), self.table.max(axis=0)
        if lay.time_features:
            low[lay.time], high[lay.time] = -1.0, 1.0
        m = self.n_zones
        low[lay.zones], high[lay.zones] = self.state_low[:m], self.state_high[:m]
        activities = np.unique(self.forcing.activity)
        t_lo, t_hi = self.state_low[:m].mean(), self.state_high[:m].mean()
        if self.envelope:
            low[lay.occupants] = 0.0
            high[lay.occupants] = self.model.gains.people_peak()
        elif np.isfinite(t_lo) and np.isfinite(t_hi):
            q_lo, q_hi = _quadratic_range(self.occupant_heat, activities, t_lo, t_hi)
            w = self.occupant_weights
            low[lay.occupants] = np.minimum(w * q_lo, w * q_hi)
            high[lay.occupants] = np.maximum(w * q_lo, w * q_hi)
        else:
            low[lay.occupants], high[lay.occupants] = -np.inf, np.inf
        low, high = _pad(low, high)
        return spaces.Box(low, high, dtype=np.float64)

    def observe(self, obs: np.ndarray, j: int | np.ndarray, activity: float | np.ndarray, T_occupants: np.ndarray,
                T: np.ndarray, people: Callable[[Any, np.ndarray], np.ndarray] | None = None) -> np.ndarray:
        """Fill observation(s) `obs`, rows of `table` at step(s) j ((size,) or (N, size)), with zone temperatures
        T (degC) and the occupants' heat (W) at the mean of T_occupants with the activity of j (W/person;
        envelope: the scheduled people of j at T_occupants, through `people` if given); returns obs."""
        obs[..., :self.n_zones] = T
        if self.envelope:
            obs[..., self.layout.occupants] = (people or self.people_heat)(j, T_occupants)
        elif self.occupied:
            heat = self.occupant_heat(activity, T_occupants @ self.mean_weights)
            np.multiply(np.expand_dims(heat, -1), self.occupant_weights, out=obs[..., self.layout.occupants])
        return obs

    def outcome(self, a: np.ndarray, magnitude: np.ndarray, q: np.ndarray, T_prev: np.ndarray, T: np.ndarray,
                k: int | np.ndarray, clipped: bool | np.ndarray) -> tuple[Any, dict[str, Any]]:
        """Reward and info of step(s) k: commands a in [-1, 1] (their magnitudes before the AC map), heat q (W),
        zone temperatures before and after (degC); one step ((M,)) or N at once ((N, M)).

        info: "energy" (J, |Q| dt summed), "comfort_deviation" (K, RMS of T - target over the HVAC zones),
        "reward_terms", "action_clipped".
        """
        err = T - self.target
        if self.masked:
            err *= self.ac_map
        return self.judge(a, q, T_prev, T, err, _norms(a), _norms(err), self.settings.dt * (magnitude @ self.q_scale),
                          k, clipped)

    def judge(self, a: np.ndarray, q: np.ndarray, T_prev: np.ndarray, T: np.ndarray, err: np.ndarray,
              action_norm: Any, error_norm: Any, energy: Any, k: int | np.ndarray,
              clipped: bool | np.ndarray) -> tuple[Any, dict[str, Any]]:
        """Reward and info of step(s) k from what `outcome` computes first: the errors ac_map (T - target) in K,
        ||a||, ||err|| and the energy (J); the env's step in C (native/env_step.c) computes those itself."""
        # Positional: a keyword Transition costs half a microsecond more, a tenth of a light building's step.
        out = self.reward(Transition(a, q, T_prev, T, self.target, self.ac_map, err, action_norm, error_norm, energy,
                                     self.settings.dt, k))
        reward, terms = out if isinstance(out, tuple) else (out, {})
        return reward, {"energy": energy, "comfort_deviation": error_norm * self.inv_sqrt_hvac,
                        "reward_terms": terms, "action_clipped": clipped}

    def action_from_command(self, command: np.ndarray) -> np.ndarray:
        """The action for HVAC commands in [-1, 1]: float32 for a Box, the nearest levels for MultiDiscrete."""
        c = np.clip(np.asarray(command, dtype=np.float64), -1.0, 1.0)
        if self.discrete:
            return np.minimum(np.rint((c + 1.0) * (DISCRETE_LEVELS / 2.0)), DISCRETE_LEVELS - 1).astype(np.int64)
        return c.astype(np.float32)

    def command(self, action: Any) -> tuple[np.ndarray, np.ndarray, bool]:
        """One action (M,) -> HVAC command in [-1, 1] (AC map applied), its magnitude before the map, clipped?

        NaN, inf or a wrong shape raise ValueError.
        """
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self._action_shape:
            raise ValueError(f"action must have shape {self._action_shape} (one command a zone), got {a.shape}")
        a, magnitude, outside = self._clean(a, action)
        return a, magnitude, outside is not None

    def commands(self, actions: Any, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A batch of n actions (n, M) -> commands, magnitudes, and which rows were clipped (see `command`)."""
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (n, *self._action_shape):
            raise ValueError(f"actions must have shape ({n}, {self.n_zones}), got {a.shape}")
        a, magnitude, outside = self._clean(a, actions)
        return a, magnitude, np.zeros(n, dtype=bool) if outside is None else outside.any(axis=1)

    def _clean(self, a: np.ndarray, given: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Levels to commands, the range check and clipping, the AC map; the entries clipped (None: none)."""
        if self.discrete:
            a = a * (2.0 / DISCRETE_LEVELS) - 1.0
        magnitude = np.abs(a)
        outside = None
        if not magnitude.max() <= 1.0:  # also true for NaN
            if not np.all(np.isfinite(a)):
                raise ValueError(f"action has NaN or infinite entries: {given!r}")
            outside = magnitude > 1.0
            a = np.clip(a, -1.0, 1.0)
            magnitude = np.minimum(magnitude, 1.0)
        if self.masked:
            a = a * self.ac_map
        return a, magnitude, outside
