"""Sweeps and RL training on a local Ray cluster of 2 workers (the `ray` extra)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ray = pytest.importorskip("ray")

from bear_fmu.cache import CACHE_DIR_ENV  # noqa: E402
from bear_fmu.energyplus.protocols import Period  # noqa: E402
from bear_fmu.validation.sweep import Matrix, run_matrix  # noqa: E402

TUCSON = "USA_AZ_Tucson-Davis-Monthan.AFB.722745_TMY3.epw"
TASK_TITLE = "ray::_run_shipped"  # the process title of a Ray worker running a sweep case


@pytest.fixture(scope="module")
def cluster(module_cache):
    """A local Ray cluster of 2 CPUs, shut down at the end of the module."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def matrix(shared_dir: Path) -> Matrix:
    """4 short cases: OfficeSmall in Chicago (a name) and Tucson (an EPW file, shipped to the workers as bytes),
    free-floating with and without gains, 3 days."""
    return Matrix(("OfficeSmall",), ("Chicago", str(shared_dir / "weather" / TUCSON)),
                  ("free-float", "free-float-no-gains"), Period.parse("01-01:01-03"), physics=("paper",),
                  warmup_days=1.0)


@pytest.fixture(scope="module")
def local_sweep(module_cache, matrix: Matrix, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The matrix run by local processes (forked before Ray starts): the reference the Ray sweeps must equal."""
    out = tmp_path_factory.mktemp("local")
    run_matrix(matrix, out, jobs=2, command="sweep")
    return out


def _folder(path: Path) -> dict[str, bytes]:
    """Every file under a folder, by relative path; the summaries without the harness's own seconds per case
    (`bear_seconds`, a wall-clock time that no two runs share)."""
    files = {}
    for f in sorted(path.rglob("*")):
        if not f.is_file():
            continue
        data = f.read_bytes()
        if f.name == "summary.csv":
            data = pd.read_csv(f).drop(columns="bear_seconds").to_csv(index=False).encode()
        elif f.name == "summary.json":
            data = json.dumps([{k: v for k, v in row.items() if k != "bear_seconds"} for row in json.loads(data)]
                              ).encode()
        files[str(f.relative_to(path))] = data
    return files


def _trace_times() -> dict[str, float]:
    """Modification times of the cached traces."""
    root = Path(os.environ[CACHE_DIR_ENV])
    return {str(f): f.stat().st_mtime_ns for f in root.rglob("trace.csv")}


def test_ray_sweep_equals_the_local_sweep(matrix: Matrix, local_sweep: Path, cluster, tmp_path: Path) -> None:
    local = _folder(local_sweep)
    assert len(pd.read_csv(local_sweep / "summary.csv")) == 4 and b"Failed cases" not in local["summary.md"]
    traces = _trace_times()
    assert len(traces) == 4
    run_matrix(matrix, tmp_path, engine="ray", command="sweep")
    assert _folder(tmp_path) == local  # summary.md/.csv/.json and every case's report, byte for byte
    assert _trace_times() == traces  # the workers reused the cached traces (this machine's cache)


def test_a_failing_case_is_reported_and_the_others_kept(matrix: Matrix, local_sweep: Path, cluster,
                                                        tmp_path: Path) -> None:
    bad = Matrix(("OfficeSmall", "NoSuchBuilding"), ("Chicago",), ("free-float",), matrix.period,
                 physics=("paper",), warmup_days=1.0)
    table = run_matrix(bad, tmp_path, engine="ray", reports=False)
    assert table["building"].tolist() == ["OfficeSmall", "NoSuchBuilding"]
    assert pd.isna(table["error"][0]) and "NoSuchBuilding" in table["error"][1]
    reference = pd.read_csv(local_sweep / "summary.csv")
    assert table["T_rmse"][0] == pytest.approx(reference["T_rmse"][0], abs=1e-4)
    assert "## Failed cases" in (tmp_path / "summary.md").read_text()


def _parent(pid: int) -> int:
    """A process's parent id (from /proc)."""
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])


def _case_worker() -> int | None:
    """The pid of a worker of this test's cluster (its raylet a child of this process) running a case."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            title = (entry / "cmdline").read_bytes().split(b"\0")[0].decode(errors="replace")
            pid = int(entry.name)
            if title.startswith(TASK_TITLE) and _parent(_parent(pid)) == os.getpid():
                return pid
        except (OSError, ValueError, IndexError):
            continue
    return None


def _case_folders() -> set[Path]:
    """The sweep cases' temporary folders in this session's temporary folder."""
    temp = Path(tempfile.gettempdir())
    return {*temp.glob("bear-fmu-case-*"), *temp.glob("bear-fmu-inputs-*")}


def test_a_worker_killed_mid_sweep_is_retried(matrix: Matrix, local_sweep: Path, cluster, tmp_path: Path) -> None:
    before = _case_folders()
    done: dict[str, pd.DataFrame] = {}
    sweep = threading.Thread(target=lambda: done.setdefault("table", run_matrix(matrix, tmp_path, engine="ray",
                                                                                 command="sweep")))
    sweep.start()
    killed = None
    while killed is None and sweep.is_alive():
        killed = _case_worker()
        time.sleep(0.02)
    assert killed is not None, "no worker was seen running a case"
    os.kill(killed, signal.SIGKILL)
    sweep.join()
    table = done["table"]
    assert table["error"].isna().all()
    assert sorted(table["climate"]) == sorted(pd.read_csv(local_sweep / "summary.csv")["climate"])  # each once
    assert _folder(tmp_path) == _folder(local_sweep)
    # A SIGKILLed worker cannot remove its case's folders (its retry removed its own): at most the killed case's
    # two are left, and the test removes them.
    left = _case_folders() - before
    assert len(left) <= 2, sorted(p.name for p in left)
    for folder in left:
        shutil.rmtree(folder)


def test_rllib_ppo_two_iterations_then_evaluate(cluster, shared_dir: Path) -> None:
    from bear_fmu.control import evaluate
    from bear_fmu.env import BearEnv, EnvConfig, MixedBearEnv
    from bear_fmu.env.rllib import module_policy, ppo_config, train

    config = EnvConfig.make("OfficeSmall", ("Chicago", str(shared_dir / "weather" / TUCSON)), episode_days=1,
                            random_start=True, physics="paper", beta=0.9)
    algo = ppo_config(config, workers=2, rollout_steps=24, minibatch=24).build_algo()
    try:
        curve = list(train(algo, 2))
        assert [row["iteration"] for row in curve] == [1, 2]
        assert [row["env_steps"] for row in curve] == [48.0, 96.0]  # 2 runners x 24 steps an iteration
        assert np.isfinite(curve[1]["episode_return_mean"])  # one-day episodes ended
        policy = module_policy(algo)
    finally:
        algo.stop()
    mix = MixedBearEnv(config)
    env = BearEnv(config.variants[1], backend="native")
    result = evaluate(env, mix.policy_for(1, policy), seed=0)
    assert result.summary["steps"] == 24
    commands = result.steps.filter(like="u[").to_numpy()
    assert np.all(np.abs(commands) <= 1.0) and np.ptp(commands) > 0  # the policy's own, varying, commands
    first = np.asarray(policy(mix.pad(env.reset(seed=0)[0])))[: env.task.n_zones]
    np.testing.assert_allclose(commands[0], first, rtol=0, atol=1e-6)


def _chunks(episodes: list) -> list[tuple]:
    """Each episode chunk's data: its start, flags, lookback, observations, actions, rewards, model outputs, infos."""
    return [(e.t_started, len(e), bool(e.is_terminated), bool(e.is_truncated), e.observations.lookback,
             np.asarray(e.observations.data), np.asarray(e.actions.data), np.asarray(e.rewards.data),
             {k: np.asarray(v.data) for k, v in e.extra_model_outputs.items()}, list(e.infos.data))
            for e in episodes]


@pytest.mark.parametrize("vector", [True, False], ids=["BearVectorEnv", "gymnasium SyncVectorEnv"])
def test_the_batch_runner_samples_the_episodes_of_rllibs_own_runner(cluster, vector: bool) -> None:
    """BatchEnvRunner and RLlib's SingleAgentEnvRunner with the same weights and random numbers sample the same
    episode chunks over three calls (one-day episodes ending within a call, chunks continued across calls, then
    random actions after a forced reset): observations, actions, rewards, log-probabilities, infos, lookbacks,
    flags, and the episode returns RLlib reports."""
    import torch
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

    from bear_fmu.env import EnvConfig
    from bear_fmu.env.rllib import BatchEnvRunner, ppo_config

    config = EnvConfig.make("OfficeSmall", "Chicago", episode_days=1, random_start=True, physics="paper")
    algos = [ppo_config(config, workers=0, envs_per_worker=4, vector=vector, rollout_steps=30)
             .env_runners(env_runner_cls=cls).build_algo() for cls in (SingleAgentEnvRunner, BatchEnvRunner)]
    try:
        own, batch = (a.env_runner for a in algos)
        assert type(batch) is BatchEnvRunner and batch._batched()
        batch.module.load_state_dict(own.module.state_dict())
        for call, random_actions in enumerate([False, False, True]):
            sampled = []
            for runner in (own, batch):
                torch.manual_seed(call)
                runner.env.action_space.seed(call)
                sampled.append(_chunks(runner.sample(num_timesteps=4 * 30, random_actions=random_actions,
                                                     force_reset=random_actions)))
            assert len(sampled[0]) == len(sampled[1]) > 4  # episodes ended in the call
            for a, b in zip(*sampled):
                assert a[:5] == b[:5]
                for x, y in zip(a[5:8], b[5:8]):
                    np.testing.assert_array_equal(x, y)
                assert a[8].keys() == b[8].keys()
                for key in a[8]:
                    np.testing.assert_array_equal(a[8][key], b[8][key])
                assert len(a[9]) == len(b[9])
                for x, y in zip(a[9], b[9]):
                    assert x.keys() == y.keys() and all(np.all(x[k] == y[k]) for k in x if k != "reward_terms")
        returns = [r.get_metrics()["episode_return_mean"].peek() for r in (own, batch)]
        assert np.isfinite(returns[0]) and returns[0] == returns[1]
    finally:
        for a in algos:
            a.stop()
