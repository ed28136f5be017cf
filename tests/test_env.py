"""BearEnv: BEAR-classic parity, the gymnasium contract, both backends, actions, rewards, episodes."""

from __future__ import annotations

import gc
import tempfile
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bear_fmu.env  # noqa: F401  (registers bear_fmu/Building-v0)
from bear_fmu.env import BearEnv, L2Reward, Transition
from bear_fmu.weather import read_epw, resolve_weather
from env_helpers import assert_c_step_is_the_numpy_step
from reference_cases import reference_settings, reference_spec

CASES = [
    "OfficeMedium_HotDry_Tucson_default", "OfficeSmall_HotDry_Tucson_default",
    "RetailStripmall_HotDry_Tucson_default", "Warehouse_HotDry_Tucson_default",
    "RestaurantSitDown_HotDry_Tucson_default", "RetailStandalone_HotDry_Tucson_default",
    "OfficeMedium_HotDry_Tucson_occupied_900s",
]


@pytest.fixture(scope="module")
def tucson(shared_dir):
    """The Tucson weather (BEAR's Hot_Dry file), read once."""
    return read_epw(resolve_weather("Hot_Dry").path)


@pytest.fixture(scope="module")
def small(bear_reference):
    """OfficeSmall (6 zones) as BEAR parsed it."""
    return reference_spec(bear_reference["OfficeSmall_HotDry_Tucson_default"])


def _run(env: gym.Env, actions: np.ndarray, seed: int = 0, options: dict | None = None):
    """Observations (reset first), rewards and infos of a run of fixed actions."""
    obs, _ = env.reset(seed=seed, options=options)
    observations, rewards, infos = [obs], [], []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards), infos


@pytest.mark.parametrize("case", CASES)
def test_classic_reproduces_bear(bear_reference, tucson, case):
    record = bear_reference[case]
    env = BearEnv(reference_spec(record), tucson, reference_settings(record), backend="native", classic=True)
    actions = np.array(record["actions"], dtype=np.float32)  # BEAR's action space is float32
    observations, rewards, _ = _run(env, actions)
    np.testing.assert_allclose(observations, np.array(record["observations"]), rtol=0, atol=1e-6)
    np.testing.assert_allclose(rewards, np.array(record["rewards"]), rtol=0, atol=1e-6)


@pytest.mark.parametrize("backend", ["native", "fmu"])
@pytest.mark.parametrize("options", [{}, {"classic": True, "action_type": "discrete"},
                                     {"forecast": 3, "time_features": True, "random_start": True,
                                      "episode_days": 2, "full_occ": [1, 2, 0, 0, 3, 1]}])
def test_checkers_pass(small, tucson, backend, options):
    env = gym.make("bear_fmu/Building-v0", building=small, weather=tucson, backend=backend, **options)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("classic", [False, True])
def test_backends_agree(small, tucson, classic):
    kwargs = dict(classic=classic, episode_days=1, random_start=True, full_occ=[1, 0, 2, 0, 1, 3])
    fmu = BearEnv(small, tucson, backend="fmu", **kwargs)
    native = BearEnv(small, tucson, backend="native", **kwargs)
    actions = np.random.default_rng(3).uniform(-1.3, 1.3, (24, 6)).astype(np.float32)
    for seed, options in [(7, None), (8, {"T_start": [18, 19, 20, 21, 22, 23]}), (7, None)]:
        obs_f, rew_f, info_f = _run(fmu, actions, seed, options)
        obs_n, rew_n, info_n = _run(native, actions, seed, options)
        assert obs_f.shape == (25, fmu.observation_space.shape[0])
        np.testing.assert_allclose(obs_f, obs_n, rtol=0, atol=1e-9)
        np.testing.assert_allclose(rew_f, rew_n, rtol=0, atol=1e-9)
        assert [i["energy"] for i in info_f] == pytest.approx([i["energy"] for i in info_n], rel=1e-12)
    fmu.close()


@pytest.mark.parametrize("options", [{"classic": True}, {"full_occ": [1, 2, 0, 0, 3, 1], "forecast": 2},
                                     {"action_type": "discrete", "time_features": True},
                                     {"ac_map": [1, 0, 1, 1, 0, 1], "beta": 0.3},
                                     {"reward": lambda t: -float(t.energy) * 1e-6 - float(t.error @ t.error)}])
def test_the_step_in_c_is_the_numpy_step(small, tucson, options):
    """The native env's whole step in C (actions as arrays) against its numpy path (the same actions as lists), with
    clipped actions, BEAR's observation, occupants, discrete levels, masked zones and a custom reward."""
    rng = np.random.default_rng(5)
    if options.get("action_type") == "discrete":
        actions = rng.integers(0, 200, (30, 6))
    else:
        actions = rng.uniform(-1.4, 1.4, (30, 6)).astype(np.float32)
    assert_c_step_is_the_numpy_step(lambda: BearEnv(small, tucson, backend="native", episode_days=1, **options),
                                    actions)


def test_fmu_reset_restores_state_without_reinstantiating(small, tucson, monkeypatch):
    import bear_fmu.fmu

    env = BearEnv(small, tucson, backend="fmu", episode_days=1)
    created = []
    original = bear_fmu.fmu.FmuStepper.__init__
    monkeypatch.setattr(bear_fmu.fmu.FmuStepper, "__init__",
                        lambda self, *a, **k: (created.append(1), original(self, *a, **k))[1])
    first, _, _ = _run(env, np.full((24, 6), 0.5, dtype=np.float32))
    again, _, _ = _run(env, np.full((24, 6), 0.5, dtype=np.float32))
    np.testing.assert_array_equal(first, again)
    assert created == []
    env.close()


def test_make_by_building_name():
    env = gym.make("bear_fmu/Building-v0", building="OfficeSmall", weather="Hot_Dry", backend="native")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3 * env.unwrapped.model.n_zones + 2,)


def test_bad_actions_raise_and_out_of_box_actions_clip(small, tucson):
    env = BearEnv(small, tucson, backend="native")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(6))
    env.reset()
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([0, 0, np.nan, 0, 0, 0]))
    with pytest.raises(ValueError, match="NaN or infinite"):
        env.step(np.array([0, 0, np.inf, 0, 0, 0]))
    with pytest.raises(ValueError, match=r"shape \(6,\)"):
        env.step(np.zeros(5))
    with pytest.raises(ValueError, match=r"shape \(6,\)"):
        env.step(np.zeros((2, 6)))
    _, _, _, _, info = env.step(np.full(6, 0.5))
    assert info["action_clipped"] is False
    _, _, _, _, info = env.step(np.array([2.0, -3.0, 0, 0, 0, 0]))
    assert info["action_clipped"] is True
    assert info["energy"] == pytest.approx(2 * env.task.settings.max_power * env.task.settings.dt)


def test_masked_zones_ignore_their_command(small, tucson):
    ac = [1, 0, 1, 0, 1, 0]
    env = BearEnv(small, tucson, backend="native", ac_map=ac)
    other = BearEnv(small, tucson, backend="native", ac_map=ac)
    a = np.array([0.3, 1.0, -0.2, -1.0, 0.1, 0.7])
    _, r1, *_, i1 = _run(env, [a])
    _, r2, *_, i2 = _run(other, [a * np.array(ac)])
    assert r1 == pytest.approx(r2) and i1[0]["energy"] == pytest.approx(i2[0]["energy"])


def test_discrete_levels_map_to_commands(small, tucson):
    env = BearEnv(small, tucson, backend="native", action_type="discrete")
    cont = BearEnv(small, tucson, backend="native")
    levels = np.array([0, 50, 100, 150, 199, 120])
    o1, r1, _ = _run(env, [levels])
    o2, r2, _ = _run(cont, [levels / 100.0 - 1.0])
    np.testing.assert_allclose(o1, o2)
    np.testing.assert_array_equal(env.task.action_from_command(levels / 100.0 - 1.0), levels)


def test_reward_forms_and_breakdown(small, tucson):
    beta = 0.8
    env = BearEnv(small, tucson, backend="native", beta=beta, target=21.0)
    env.reset()
    a = np.array([0.5, -0.5, 0.0, 1.0, 0.2, -0.1])
    _, reward, _, _, info = env.step(a)
    T = env.zone_temperatures
    expected = -(1 - beta) * np.linalg.norm(a) - beta * np.linalg.norm(T - 21.0)
    assert reward == pytest.approx(expected, rel=1e-12)
    assert info["reward_terms"]["energy"] + info["reward_terms"]["comfort"] == pytest.approx(reward)
    assert info["comfort_deviation"] == pytest.approx(np.sqrt(np.mean((T - 21.0) ** 2)))
    assert info["energy"] == pytest.approx(np.abs(a).sum() * 8000.0 * 3600.0)
    assert L2Reward.bear((0.001, 0.999)).energy_weight == pytest.approx(0.024)
    with pytest.raises(ValueError, match="beta"):
        L2Reward.paper(1.5)


def test_custom_reward_sees_the_transition(small, tucson):
    seen: list[Transition] = []

    def reward(t: Transition):
        seen.append((t.step, t.T_prev.copy(), t.T.copy(), t.energy))
        return -float(np.abs(t.T - t.target).max()), {"worst": -float(np.abs(t.error).max())}

    env = BearEnv(small, tucson, backend="native", reward=reward)
    obs0, _ = env.reset()
    obs1, r, _, _, info = env.step(np.zeros(6))
    step, T_prev, T, energy = seen[0]
    assert step == 0 and energy == 0.0
    np.testing.assert_array_equal(T_prev, obs0[:6])
    np.testing.assert_array_equal(T, obs1[:6])
    assert r == pytest.approx(-np.abs(T - 22.0).max()) and info["reward_terms"] == {"worst": r}
    with pytest.raises(ValueError, match="beta"):
        BearEnv(small, tucson, backend="native", reward=reward, beta=0.5)


def test_episodes_start_length_and_seeded_random_start(small, tucson):
    env = BearEnv(small, tucson, backend="native", start="03-01", episode_days=2)
    _, info = env.reset()
    assert info["step"] == (31 + 28) * 24
    steps = 0
    truncated = False
    while not truncated:
        _, _, terminated, truncated, _ = env.step(np.zeros(6))
        assert terminated is False
        steps += 1
    assert steps == 48
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(6))
    assert env.reset(options={"start": "12-01"})[1]["step"] == 334 * 24

    rand = BearEnv(small, tucson, backend="native", random_start=True, episode_days=1)
    starts = [rand.reset(seed=s)[1]["step"] for s in (1, 2, 1)]
    assert starts[0] == starts[2] and starts[0] % 24 == 0
    assert len({rand.reset(seed=s)[1]["step"] for s in range(10)}) > 1
    with pytest.raises(ValueError, match="episode_days"):
        BearEnv(small, tucson, backend="native", random_start=True)
    with pytest.raises(ValueError, match="runs past"):
        BearEnv(small, tucson, backend="native", start="12-30", episode_days=5)
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"T_initial": 20})


def test_observation_layout_forecast_and_time(small, tucson):
    env = BearEnv(small, tucson, backend="native", forecast=2, time_features=True, start="01-02")
    lay, forcing = env.task.layout, env.task.forcing
    obs, info = env.reset()
    k = info["step"]
    assert obs[lay.t_out] == forcing.t_out[k]
    np.testing.assert_array_equal(obs[lay.ghi], forcing.ghi[k])
    np.testing.assert_array_equal(obs[lay.forecast_t_out], forcing.t_out[k + 1:k + 3])
    np.testing.assert_array_equal(obs[lay.forecast_ghi], forcing.ghi[k + 1:k + 3])
    np.testing.assert_allclose(obs[lay.time], [0.0, 1.0, np.sin(2 * np.pi / 365), np.cos(2 * np.pi / 365)],
                               atol=1e-12)
    obs, *_ = env.step(np.zeros(6))
    assert obs[lay.t_out] == forcing.t_out[k + 1]  # the weather that acts on the next step
    assert obs[lay.time][0] == pytest.approx(np.sin(2 * np.pi / 24))
    assert len(env.task.observation_names) == env.observation_space.shape[0]


def test_extreme_commands_stay_within_the_observation_bounds(small, tucson):
    env = BearEnv(small, tucson, backend="native", full_occ=[1, 1, 1, 1, 1, 1], episode_days=60, start="06-01")
    assert np.all(np.isfinite(env.observation_space.high))
    for command in (1.0, -1.0):
        observations, _, _ = _run(env, np.full((24 * 60, 6), command))
        assert all(env.observation_space.contains(o) for o in observations)
    with pytest.raises(ValueError, match="T_start") as refused:
        env.reset(options={"T_start": 1000.0})
    zone = env.task.model.zone_names[0]
    assert f"T_start puts zone {zone} (T_start[0]) at 1000 degC, outside [" in str(refused.value)
    assert "give this T_start to the environment itself" in str(refused.value)
    hot = BearEnv(small, tucson, backend="native", T_start=[102.2, 22, 22, 22, 22, 22], episode_days=1)
    observation, _ = hot.reset()  # a start as hot as EnergyPlus's free-floating zones: inside its own space
    assert observation[0] == 102.2 and hot.observation_space.contains(observation)


def test_importing_the_package_registers_the_environment():
    """In a fresh interpreter, `import bear_fmu` is enough for a plain gymnasium.make."""
    import subprocess
    import sys

    code = ("import bear_fmu, gymnasium as gym; "
            "env = gym.make('bear_fmu/Building-v0', building='OfficeSmall', weather='Hot_Dry', backend='native'); "
            "print(env.unwrapped.spec.id)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "bear_fmu/Building-v0"


def test_an_fmu_env_nobody_closed_leaves_no_temporary_folder(small, tucson):
    def folders() -> set[Path]:
        """The extracted FMUs in the temporary folder."""
        return set(Path(tempfile.gettempdir()).glob("bear-fmu-*"))

    before = folders()
    env = BearEnv(small, tucson, backend="fmu", episode_days=1)
    env.reset(seed=0)
    assert len(folders() - before) == 1  # the extracted FMU
    del env
    gc.collect()
    assert folders() == before
