"""The environments on the envelope physics (OfficeSmall in Tucson): the model stepped exactly, the contract."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bear_fmu.env  # noqa: F401  (registers bear_fmu/Building-v0)
from bear_fmu.env import BearEnv, BearVectorEnv
from bear_fmu.model import BuildingModel, ModelSettings
from bear_fmu.model.gains import KELVIN
from bear_fmu.weather import read_epw, resolve_weather
from env_helpers import assert_c_step_is_the_numpy_step
from state_space import NodeHeatStep

pytest.importorskip("pyenergyplus")


@pytest.fixture(scope="module")
def tucson(shared_dir):
    """The Tucson weather (BEAR's Hot_Dry file), read once."""
    return read_epw(resolve_weather("Hot_Dry").path)


@pytest.fixture(scope="module")
def spec(tucson):
    """OfficeSmall with its envelope data from a Tucson year run (EnergyPlus once, then the cache)."""
    from bear_fmu.energyplus.envelope import load_envelope_building

    return load_envelope_building("OfficeSmall", tucson.path, progress=False)


def _env(spec, tucson, **kwargs) -> BearEnv:
    """A native envelope env of the spec."""
    return BearEnv(spec, tucson, backend="native", physics="envelope", **kwargs)


def _run(env: gym.Env, actions: np.ndarray, **reset):
    """Observations (reset first), rewards and states of a run of fixed actions."""
    obs, _ = env.reset(**reset)
    observations, rewards, states = [obs], [], [env.unwrapped.state]
    for a in actions:
        obs, reward, *_ = env.step(a)
        observations.append(obs)
        rewards.append(reward)
        states.append(env.unwrapped.state)
    return np.array(observations), np.array(rewards), np.array(states)


def test_checkers_pass(spec, tucson):
    env = gym.make("bear_fmu/Building-v0", building=spec, weather=tucson, backend="native", physics="envelope",
                   forecast=2, time_features=True, random_start=True, episode_days=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_bounds_beyond_what_the_physics_takes_are_infinite(spec, tucson):
    """100 kW of cooling per zone takes OfficeSmall's zones below absolute zero within the bounds' year (the
    default 8 kW does so in some prototypes' closets and corridors, or heats them until the held films run
    away): the env still builds, the lows of its state infinite, the highs of the heating run finite, no NaN in
    the space, its start inside it; a megawatt breaks the heating run too."""
    def box(power):
        env = _env(spec, tucson, settings=ModelSettings(physics="envelope", max_power=power), episode_days=1)
        zones = env.unwrapped.task.layout.zones
        space = env.observation_space
        assert not np.isnan(space.low).any() and not np.isnan(space.high).any()
        assert space.contains(env.reset(seed=0)[0])
        return space.low[zones], space.high[zones]

    low, high = box(1e5)
    assert np.all(low == -np.inf) and np.all(np.isfinite(high)) and np.all(high > 100.0)
    low, high = box(1e6)
    assert np.all(low == -np.inf) and np.all(high == np.inf)
    low, high = box(8000.0)  # the default: within what the physics takes
    assert np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low > -KELVIN)


def test_trajectory_is_the_model_stepped_with_its_node_heat(spec, tucson):
    env = _env(spec, tucson, start="07-03", episode_days=2)  # a Monday and Tuesday
    actions = np.random.default_rng(1).uniform(-1, 1, (48, 6))
    observations, _, states = _run(env, actions)
    model = BuildingModel(spec, ModelSettings(physics="envelope"))
    stepper = NodeHeatStep(model, 3600.0)
    first = (31 + 28 + 31 + 30 + 31 + 30 + 2) * 24
    data = tucson.data
    x = np.full(model.n_states, 22.0)  # uniform T_start: every node at it
    expected = [x]
    for i, a in enumerate(actions):
        k = first + i
        ghi, dni, dhi = (float(data[c].iloc[k]) for c in ("ghi", "dni", "dhi"))
        t_out, t_ground = env.task.forcing.t_out[k], env.task.forcing.t_ground[k]
        q = model.node_heat(k * 3600.0, x, t_out, t_ground, ghi, dni, dhi, q_air=np.asarray(a) * 8000.0)
        x = stepper.step(x, t_out, t_ground, ghi, q)
        expected.append(x)
    # The env takes the fused step (Step.step): the same sums in another order, the films' cube roots
    # carrying the round-off over the 48 steps.
    np.testing.assert_allclose(states, expected, rtol=0, atol=1e-8)
    np.testing.assert_allclose(observations[:, :6], states[:, :6], rtol=0, atol=0)
    occupants = observations[:, env.task.layout.occupants]
    assert np.all(occupants >= 0) and occupants.max() > 0  # the schedule's people, by day


def test_reset_is_reproducible_and_warmup_settles_the_mass(spec, tucson):
    env = _env(spec, tucson, random_start=True, episode_days=1, warmup_days=3)
    actions = np.random.default_rng(2).uniform(-1, 1, (24, 6))
    first = _run(env, actions, seed=5)
    again = _run(env, actions, seed=5)
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    x0 = first[2][0]
    np.testing.assert_array_equal(x0[:6], 22.0)  # the air is held at T_start during warm-up
    assert np.abs(x0[6:] - 22.0).max() > 1.0
    cold = _env(spec, tucson, T_start=[18, 19, 20, 21, 22, 23], episode_days=1)
    cold.reset()
    np.testing.assert_array_equal(cold.state[:6], [18, 19, 20, 21, 22, 23])
    assert 18 <= cold.state.min() and cold.state.max() <= 23


def test_the_step_in_c_is_the_numpy_step(spec, tucson):
    """The envelope env's whole step in C, with its scheduled occupants in the observation, against its numpy path
    over two days from a random start, actions beyond the box included."""
    actions = np.random.default_rng(8).uniform(-1.2, 1.2, (48, len(spec.zones))).astype(np.float32)
    assert_c_step_is_the_numpy_step(lambda: _env(spec, tucson, episode_days=2, random_start=True), actions, seed=3)


def test_vector_env_equals_single_envs(spec, tucson):
    starts = ["01-01", "05-01", "08-15"]
    kwargs = dict(episode_days=1, ac_map=[1, 1, 1, 1, 1, 0], physics="envelope", warmup_days=1)
    vector = BearVectorEnv(3, spec, tucson, start=starts, **kwargs)
    sync = gym.vector.SyncVectorEnv([lambda s=s: BearEnv(spec, tucson, backend="native", start=s, **kwargs)
                                     for s in starts])
    np.testing.assert_array_equal(vector.reset(seed=3)[0], sync.reset(seed=3)[0])
    rng = np.random.default_rng(4)
    for _ in range(30):  # through an autoreset
        actions = rng.uniform(-1, 1, (3, 6))
        for mine, theirs in zip(vector.step(actions)[:4], sync.step(actions)[:4]):
            np.testing.assert_allclose(mine, theirs, rtol=1e-12, atol=1e-9)


def test_envelope_arguments_are_checked(spec, tucson):
    with pytest.raises(ValueError, match="warmup_days needs backend='native'"):
        BearEnv(spec, tucson, backend="fmu", physics="envelope", warmup_days=1)
    with pytest.raises(ValueError, match="schedules"):
        _env(spec, tucson, full_occ=[1] * 6)
    with pytest.raises(ValueError, match="warms envelope mass"):
        BearEnv(spec, tucson, backend="native", physics="paper", warmup_days=1)


def test_the_default_physics_is_envelope_where_the_spec_carries_it(spec, tucson):
    from bear_fmu.energyplus.buildings import load_building

    assert BearEnv(spec, tucson, backend="native").task.settings.physics == "envelope"
    zone_boxes = load_building("OfficeSmall", progress=False)  # the same building without the envelope data
    assert BearEnv(zone_boxes, tucson, backend="native").task.settings.physics == "paper"


def test_fmu_backend_equals_native_at_the_episode_time(spec, tucson):
    kwargs = dict(physics="envelope", episode_days=1, random_start=True)
    fmu = BearEnv(spec, tucson, backend="fmu", **kwargs)
    native = BearEnv(spec, tucson, backend="native", **kwargs)
    actions = np.random.default_rng(3).uniform(-1.2, 1.2, (24, 6))
    for seed, options in [(7, None), (8, {"T_start": [18, 19, 20, 21, 22, 23]}), (9, None), (7, None)]:
        obs_f, rew_f, _ = _run(fmu, actions, seed=seed, options=options)
        obs_n, rew_n, _ = _run(native, actions, seed=seed, options=options)
        np.testing.assert_allclose(obs_f, obs_n, rtol=0, atol=1e-9)
        np.testing.assert_allclose(rew_f, rew_n, rtol=0, atol=1e-9)
    assert len({fmu.reset(seed=s)[1]["step"] for s in (7, 8, 9)}) == 3  # three times of year
    fmu.close()
