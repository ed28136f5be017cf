"""The BEAR building environment (gymnasium.Env), with the model stepped natively or through its FMU."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from ..model import BuildingModel, ModelSettings
from ..native import CStep
from .backends import NativeBackend, make_backend
from .config import BuildingSource, EnvConfig, WeatherSource, as_config
from .task import BuildingTask, EpisodeWindow

RESET_OPTIONS = ("start", "T_start")


class BearEnv(gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description

    HVAC control of a multi-zone building, BEAR's physics-principled RC model (Zhang, Shi, Chen). Each zone
    has an HVAC unit that heats (command > 0) or cools (command < 0) at up to `max_power` W; the weather of
    a TMY3 year drives the building. One step is `dt` seconds (default 3600). The model runs either through
    its FMI 2.0 FMU (`backend="fmu"`, the default) or directly (`backend="native"`): the two give the same
    trajectory.

    `physics="envelope"` (a setting) steps the envelope physics: each zone's air plus layered envelope mass
    nodes, infiltration, the building's scheduled lights, equipment and occupants and per-surface solar
    (DNI, DHI), from one EnergyPlus year run of the building in this weather (cached). Its schedules and
    solar follow the time of year, so the FMU's clock starts at the episode's time. The observation shows
    the zone air; `state` holds every node.

    ## Action Space

    An `ndarray` of shape `(M,)`, M the number of zones (in `model.zone_names` order): the HVAC command of
    each zone as a fraction of `max_power`; zones without HVAC (`ac_map` 0) ignore theirs. Commands outside
    [-1, 1] are clipped (`info["action_clipped"]`); NaN, inf or a wrong shape raise ValueError.
    With `action_type="discrete"` it is `MultiDiscrete([200] * M)`, command = level / 100 - 1 (BEAR's).

    | Num   | Action                                     | Min  | Max |
    |-------|--------------------------------------------|------|-----|
    | 0..M-1| HVAC command of zone i (heat > 0, cool < 0)| -1.0 | 1.0 |

    ## Observation Space

    An `ndarray` of shape `(3M + 2 + 2N + 4F,)`, float64, BEAR's layout; N = `forecast`, F = 1 with
    `time_features`. Bounds: zone temperatures from the model's invariant box under this weather and any
    command (cooperative RC network, steady states of the extreme inputs), the rest from the weather series.

    | Num              | Observation                                   | Unit (classic)       |
    |------------------|-----------------------------------------------|----------------------|
    | 0..M-1           | zone temperatures                             | degC                 |
    | M                | outdoor temperature                           | degC                 |
    | M+1..2M          | GHI, repeated for each zone                   | W/m2 (GHI / max GHI) |
    | 2M+1             | ground temperature                            | degC                 |
    | 2M+2..3M+1       | occupant sensible heat of each zone           | W (Q_occ_poly / 1000)|
    | 3M+2..3M+1+N     | outdoor temperature of the next N steps       | degC                 |
    | 3M+2+N..3M+1+2N  | GHI of the next N steps                       | as GHI above         |
    | last 4           | sin, cos of hour of day; of day of year       | -                    |

    The weather shown with the temperatures of step k is that of step k, which acts on the next step.
    Envelope physics: the occupant heat is that of the schedule's people of step k at each zone's air
    temperature (clipped to [0, activity] a person, as the model counts it).
    `classic=True` shows BEAR's observation exactly instead: after a step, the weather of the step just
    taken and the occupant term of the state before it (BEAR's one-step lag).

    ## Rewards

    BEAR's L2 reward, in the paper's form with `beta`:
    *r = -(1 - beta) ||a||<sub>2</sub> - beta ||ac_map (T - T<sub>target</sub>)||<sub>2</sub>*,
    with a the command in [-1, 1]. Without beta the weights are `reward_gamma` (energy, comfort); classic
    multiplies the energy weight by 24 as BEAR's code does. `reward` may be any callable taking a
    `Transition` and returning a reward or (reward, {term: value}). `info["reward_terms"]` holds the terms,
    `info["energy"]` the step's HVAC energy in J (|Q| dt summed), `info["comfort_deviation"]` the RMS of
    T - target over the HVAC zones in K, `info["action_clipped"]` whether the action was clipped.

    ## Starting State

    Zone temperatures `T_start` (default: the target) at `start` ("MM-DD", default "01-01", BEAR's t = 0),
    or at a random whole day with `random_start=True` (drawn from the seed of `reset`). `reset` options:
    `start` ("MM-DD"), `T_start` (degC, a value or one a zone). Envelope mass nodes start where conduction
    alone would settle them with the air at T_start (their zone's T_start; an inter-zone element between its
    zones'), or, with `warmup_days` N > 0 (native backend), after N repetitions of the episode's first day
    with the zone air held at T_start (EnergyPlus's warm-up with an ideal thermostat).

    ## Episode End

    `terminated` is always False: a building has no terminal state. `truncated` is True after
    `episode_days` (default: to the end of the weather year, as BEAR).

    ## Arguments

    The configuration is one `EnvConfig` (`config=`, or as the first argument; also its `to_dict` data, as
    RLlib's env_config), or the keyword arguments below, which make one (`EnvConfig.make`).

    - `building`: a `BuildingSpec` or a prototype name ("OfficeMedium", ...; built by EnergyPlus, cached).
    - `weather`: a `Weather`, a BEAR climate ("Hot_Dry"), a bundled city or an EPW path.
    - `settings`: `ModelSettings`; keyword arguments not listed here (target, ac_map, max_power, dt,
      full_occ, ...) override its fields.
    - `backend`: "fmu" or "native". `classic`: reproduce BEAR's observations and rewards.
    - `reward`, `beta`: see Rewards. `forecast`, `time_features`: see Observation Space.
    - `start`, `episode_days`, `random_start`: see Starting State. `action_type`: "continuous" or "discrete".
    - `ground12`: 12 monthly ground temperatures (degC) or "weather" (default: the model's own, else BEAR's table
      or the EPW's; `bear_fmu.energyplus.ground`).
    - `activity`: occupant activity per step (W/person; default `settings.activity`). The envelope physics
      takes occupants and activity from the building's schedules (full_occ and activity do not apply).
    - `warmup_days`: see Starting State (envelope physics only).

    ```python
    >>> env = BearEnv(EnvConfig("OfficeSmall", "Chicago", episode_days=7), backend="native")
    >>> import gymnasium as gym, bear_fmu.env  # registers bear_fmu/Building-v0
    >>> env = gym.make("bear_fmu/Building-v0", building="OfficeMedium", weather="Hot_Dry", backend="native")
    >>> obs, info = env.reset(seed=0)
    ```

    ## Version History

    * v0: Initial version.
    """

    metadata = {"render_modes": []}

    def __init__(self, building: BuildingSource | EnvConfig | Mapping[str, Any] = "OfficeMedium",
                 weather: WeatherSource = "Hot_Dry", settings: ModelSettings | None = None, *,
                 backend: str = "fmu", config: EnvConfig | Mapping[str, Any] | None = None,
                 render_mode: str | None = None, **options: Any):
        if render_mode is not None:
            raise ValueError(f"BearEnv does not render; render_mode must be None, got {render_mode!r}")
        self.config = config = as_config(config, building, weather, settings, options).single()
        self.task = task = BuildingTask(config)
        self.render_mode = None
        self.observation_space = task.observation_space
        self.action_space = task.action_space
        if isinstance(config.start, tuple):
            raise ValueError(f"BearEnv takes one start 'MM-DD', got {config.start!r}")
        self.window = EpisodeWindow.make(len(task.forcing), task.settings.dt, config.start, config.episode_days,
                                         config.random_start)
        self._backend = make_backend(backend, task)
        self._times = task.times
        self._people = None
        c_step = getattr(self._backend, "step_function", None)
        if task.envelope and isinstance(c_step, CStep):  # the occupants' heat of the observation in C too
            times = task.times
            self._people = lambda j, T: c_step.people_heat(times[j], T)
        # Bound once: attribute look-ups are a measurable share of a step.
        self._rows, self._table, self._classic = task.rows, task.table, task.classic
        self._command, self._outcome, self._observe = task.command, task.outcome, task.observe
        self._q_scale = task.q_scale
        self._judge = task.judge
        # The whole step in one C call where it can be: the native backend on the C step, an action array of the
        # action space's shape (other actions take the numpy path, the reference it is tested against).
        self._fused = isinstance(self._backend, NativeBackend) and self._backend.fused is not None
        self._action_shape = task.action_space.shape
        self._q = np.zeros(task.n_zones)
        self._T = np.zeros(task.n_zones)
        self._k = self._end = 0

    # --- read-only views for controllers and runners -------------------------------------------------
    @property
    def model(self) -> BuildingModel:
        """The BuildingModel being stepped."""
        return self.task.model

    @property
    def step_index(self) -> int:
        """Index in the weather series of the next step."""
        return self._k

    @property
    def episode_end(self) -> int:
        """Index at which the current episode is truncated."""
        return self._end

    @property
    def zone_temperatures(self) -> np.ndarray:
        """A copy of the current zone temperatures (degC)."""
        return self._T.copy()

    @property
    def state(self) -> np.ndarray:
        """A copy of the model state (degC: the zone air, then any envelope mass nodes)."""
        return self._backend.state

    # --- gymnasium API ---------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: zone temperatures T_start at the window's (or options') start."""
        super().reset(seed=seed)
        options = options or {}
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; valid: {list(RESET_OPTIONS)}")
        task = self.task
        x0 = task.reset_state(options.get("T_start"))
        first = self.window.start(self.np_random, options.get("start"))
        self._k, self._end = first, first + self.window.steps
        self._T = self._backend.reset(task.start_state(x0, first), self._times[first])
        return self._observation(first, self._T, self._T), {"step": first}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply the HVAC command for one step; observation, reward, terminated (never), truncated, info."""
        k = self._k
        if k >= self._end:
            raise RuntimeError("call reset() first: no episode is running (or it has been truncated)")
        if self._fused and type(action) is np.ndarray and action.shape == self._action_shape:
            return self._step_in_c(action, k)
        a, magnitude, clipped = self._command(action)
        q = np.multiply(a, self._q_scale, out=self._q)
        t_out, t_ground, ghi, dni, dhi, activity = self._rows[k]
        T_prev = self._T
        T = self._T = self._backend.step(self._times[k], t_out, t_ground, ghi, dni, dhi, activity, q)
        reward, info = self._outcome(a, magnitude, q, T_prev, T, k, clipped)
        self._k = k = k + 1
        if self._classic:
            obs = self._observation(k - 1, T_prev, T)
        else:
            obs = self._observation(k, T, T)
        return obs, float(reward), False, k >= self._end, info

    def _step_in_c(self, action: np.ndarray, k: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """`step` of k in one C call (the backend's `step_env`), the reward and info from its results."""
        moved = self._backend.step_env(action, k)
        if moved is None:
            self._command(action)  # raises the reference path's ValueError naming the NaN or infinite entries
        T_prev, T = moved
        self._T = T
        c = self._backend.fused
        action_norm, error_norm, energy, clipped = c.summary.tolist()
        reward, info = self._judge(c.command, c.q_hvac, T_prev, T, c.error, action_norm, error_norm, energy, k,
                                   clipped != 0.0)
        self._k = k = k + 1
        return c.obs.copy(), float(reward), False, k >= self._end, info

    def _observation(self, j: int, T_occupants: np.ndarray, T: np.ndarray) -> np.ndarray:
        """Observation of zone temperatures T with the weather of series index j and the occupant heat at
        T_occupants with the activity of j (`BuildingTask.observe`)."""
        return self._observe(self._table[j].copy(), j, self._rows[j][5], T_occupants, T, self._people)

    def close(self) -> None:
        """Release the backend (an FMU instance)."""
        self._backend.close()
