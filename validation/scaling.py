"""Ray scaling on this machine: sweep cases per minute and RLlib env steps per second with 1 and 2 workers, and
RLlib's sampling per worker against the bare vector env; writes validation/results/scaling.md (and .json).

    python validation/scaling.py [--out validation/results/scaling.md] [--cases 8] [--envs 64,256]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

COMMAND = "python validation/scaling.py"
SWEEP = dict(buildings=("OfficeSmall",), protocols=("free-float", "free-float-no-gains"), period="01-01:01-07")
CLIMATES = ("Chicago", "Tampa", "Phoenix", "Denver", "Miami", "Fresno", "Newark", "Boulder")
# The sampled environments, lightest to heaviest step: RLlib's per-step cost is the same for each.
ENVS = (dict(building="OfficeMedium", weather="Hot_Dry", physics="paper"),
        dict(building="OfficeMedium", weather="Hot_Dry", physics="envelope"),
        dict(building="SchoolPrimary", weather="Chicago", physics="envelope"))
MAIN = 1  # the environment of the 1- and 2-worker table
RUNNERS = ("BatchEnvRunner", "SingleAgentEnvRunner")  # bear_fmu's (ppo_config's), RLlib's own


def sweep_rate(cases: int, workers: int) -> float:
    """Cases per minute of a Ray sweep on a local cluster of `workers` CPUs, every EnergyPlus run and FMU
    build done afresh (no cache), a week of OfficeSmall per case."""
    import ray

    from bear_fmu.energyplus.protocols import Period
    from bear_fmu.validation.sweep import Matrix, run_matrix

    climates = CLIMATES[: (cases + 1) // 2]
    matrix = Matrix(SWEEP["buildings"], climates, SWEEP["protocols"], Period.parse(SWEEP["period"]),
                    physics=("paper",), warmup_days=1.0)
    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    try:
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            table = run_matrix(matrix, out, reports=False, cache=False, engine="ray")
            elapsed = time.perf_counter() - t0
    finally:
        ray.shutdown()
    if table["error"].notna().any():
        raise RuntimeError(f"sweep cases failed: {table['error'].dropna().tolist()}")
    return len(matrix.cases()) / elapsed * 60.0


def _best_rates(runner: object, env_config: dict, envs: int, steps: int, reps: int) -> tuple[float, float]:
    """In an env runner's process: the best of `reps` alternating measurements of the bare vector env (a
    BearVectorEnv of `envs`, random actions) and of the runner's sampling (PPO's policy), env steps/s."""
    from bear_fmu.env.rllib import make_env

    bare_env = make_env({**env_config, "num_envs": envs})
    bare_env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, *bare_env.action_space.shape)).astype(np.float32)
    bare = sampled = 0.0
    for _ in range(reps):
        t0 = time.perf_counter()
        for a in actions:
            bare_env.step(a)
        bare = max(bare, envs * steps / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        n = sum(len(e) for e in runner.sample(num_timesteps=envs * steps, random_actions=False))
        sampled = max(sampled, n / (time.perf_counter() - t0))
    return bare, sampled


REPEATS = 5  # each rate the best of as many alternating measurements: this machine's load varies by the second


def rllib_rates(env_case: dict[str, str], workers: int, envs: int, steps: int, reps: int = REPEATS,
                runner: str = RUNNERS[0]) -> list[tuple[float, float]]:
    """(bare vector env, RLlib sampling) env steps/s of each of `workers` env runners measured at once, each
    the best of `reps` (`_best_rates`), on a local cluster of `workers` + 1 CPUs; runner: one of RUNNERS."""
    import ray
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

    from bear_fmu.env import EnvConfig
    from bear_fmu.env.rllib import ppo_config

    config = EnvConfig.make(**env_case, episode_days=7)
    ray.init(num_cpus=workers + 1, include_dashboard=False, log_to_driver=False)
    try:
        ppo = ppo_config(config, workers=workers, envs_per_worker=envs, vector=True, rollout_steps=steps)
        if runner == "SingleAgentEnvRunner":
            ppo = ppo.env_runners(env_runner_cls=SingleAgentEnvRunner)
        algo = ppo.build_algo()
        data = config.to_dict()
        group = algo.env_runner_group
        group.foreach_env_runner(lambda r: r.sample(num_timesteps=envs * 2, random_actions=False),
                                 local_env_runner=False)  # warm-up: first reset, first inference
        rates = group.foreach_env_runner(lambda r: _best_rates(r, data, envs, steps, reps), local_env_runner=False)
        algo.stop()
    finally:
        ray.shutdown()
    return rates


def main(argv: list[str] | None = None) -> int:
    """Measure and write the report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="validation/results/scaling.md")
    parser.add_argument("--cases", type=int, default=8, help="sweep cases per measurement (default 8)")
    parser.add_argument("--envs", default="64,256",
                        help="envs per RLlib env runner, comma-separated; the first for the worker table (default "
                             "64,256)")
    parser.add_argument("--steps", type=int, default=100, help="steps per env measured (default 100)")
    args = parser.parse_args(argv)

    from bear_fmu.cache import atomic_write_text

    sizes = [int(v) for v in args.envs.split(",")]
    envs = sizes[0]
    # The environments' buildings come from the user cache (or one EnergyPlus run) before anything is timed.
    # Per (environment, envs per runner, runner): (bare vector env, RLlib sampling) env steps/s.
    measured = {(i, size, r): rllib_rates(e, 1, size, args.steps, runner=r)[0]
                for i, e in enumerate(ENVS) for size in sizes for r in RUNNERS}
    one = {i: measured[i, envs, RUNNERS[0]][1] for i in range(len(ENVS))}
    rl = {1: one[MAIN], 2: sum(r[1] for r in rllib_rates(ENVS[MAIN], 2, envs, args.steps))}
    sweep = {w: sweep_rate(args.cases, w) for w in (1, 2)}
    import ray

    load = os.getloadavg()[1]
    per_worker = [{"env": ENVS[i], "envs_per_runner": size, "runner": r, "bare_env_steps_per_s": b,
                   "rllib_env_steps_per_s": o} for (i, size, r), (b, o) in measured.items()]
    figures = {"load_average_5min": load, "sweep_cases_per_min": sweep, "rllib_env_steps_per_s": rl,
               "per_worker": per_worker, "envs_per_worker": envs, "cores": os.cpu_count(),
               "python": sys.version.split()[0], "ray": ray.__version__}
    climates = CLIMATES[: (args.cases + 1) // 2]
    main_env = ENVS[MAIN]

    def name(e: dict[str, str]) -> str:
        return f"{e['building']} {e['physics']} ({e['weather']})"

    lines = [
        "# Ray scaling on this machine", "",
        f"`{COMMAND}` ({os.cpu_count()} cores shared with other work: load average {load:.1f} at the end; Ray "
        f"{ray.__version__}, Python {figures['python']}). A worker is one Ray CPU: a sweep task or an RLlib env "
        "runner.", "",
        f"| workers | sweep (cases / min) | RLlib sampling, {name(main_env)} (env steps / s) |", "|---|---|---|",
        *(f"| {w} | {sweep[w]:.1f} | {rl[w]:,.0f} |" for w in (1, 2)), "",
        (f"Sweep: {len(climates) * 2} cases, {SWEEP['buildings'][0]} x {len(climates)} climates x "
         f"{', '.join(SWEEP['protocols'])}, {SWEEP['period']}, paper physics, each EnergyPlus run and FMU build "
         "afresh (no cache); every case a Ray task on a local cluster of 1 or 2 CPUs."),
        (f"RLlib: PPO's env runners (`bear_fmu.env.rllib.BatchEnvRunner`), each sampling a BearVectorEnv of "
         f"{envs} envs (RLlib's vector entry point) with the policy's inference (RLlib's default net, two "
         f"hidden layers of 256), {args.steps} steps per env, all runners at once, the best of {REPEATS} (the "
         "2-worker figure: the sum of the runners' best)."), "",
        "## Per worker, against the bare vector env", "",
        ("In one env runner's process, alternately: a bare BearVectorEnv of as many envs stepped with random "
         f"actions, and the runner sampling its own such vector env with PPO's policy; each the best of {REPEATS}, so "
         "that the other work on the machine weighs on both alike. A Ray worker keeps one thread (torch's and the C "
         "step's). `BatchEnvRunner` is the runner `ppo_config` sets, RLlib's own `SingleAgentEnvRunner` the "
         "one it replaces (the same episodes, tests/test_ray.py):"), "",
        "| environment | envs per runner | bare vector env (env steps / s) | runner | RLlib sampling (env steps / s) | "
        "RLlib / bare | RLlib's cost (us / env step) |", "|---|---|---|---|---|---|---|",
        *(f"| {name(ENVS[i])} | {size} | {b:,.0f} | {r} | {o:,.0f} | {100 * o / b:.0f} % | {1e6 / o - 1e6 / b:.0f} |"
          for (i, size, r), (b, o) in measured.items()), "",
        ("RLlib adds about the same cost to every env step whatever the building (the policy's inference, and "
         "with RLlib's own runner its connectors and episode bookkeeping, per env in Python): the share of the "
         "bare env's throughput it keeps is high for heavy buildings and small for light ones, whose vector env "
         "steps a building in well under a microsecond, and grows with the envs per runner, over which the "
         "inference's fixed cost spreads."), "",
        "## A cluster of N machines", "",
        ("Cases are independent tasks and env runners independent samplers, so throughput grows with the "
         "workers until the driver (collecting results, or PPO's learner) limits it. By the per-worker figures "
         f"measured here (1 worker: sweep {sweep[1]:.1f} cases/min, RLlib {rl[1]:,.0f} steps/s; 2 workers on 2 "
         f"shared cores: {sweep[2] / sweep[1]:.2f} and {rl[2] / rl[1]:.2f} times that), a cluster of N machines "
         f"of c such cores gives about N c x {sweep[1]:.1f} cases/min and N c x {rl[1]:,.0f} env steps/s:"), "",
        "| machines x cores | sweep (cases / min) | RLlib sampling (env steps / s) | 1,536 week cases |",
        "|---|---|---|---|",
        *(f"| {n} x {c} | {n * c * sweep[1]:,.0f} | {n * c * rl[1]:,.0f} | {1536 / (n * c * sweep[1]):,.1f} min |"
          for n, c in ((1, 2), (4, 8), (16, 16), (64, 32))), "",
        *([(f"Here the second worker found no free core (load average {load:.1f} on {os.cpu_count()} cores, "
            "other work running): the 2-worker figures measure this machine's load, not Ray's scaling, and the "
            "extrapolation takes the 1-worker figure per free core."), ""]
          if min(sweep[2] / sweep[1], rl[2] / rl[1]) < 1.5 else []),
        ("The 1,536 cases of the issue are EnergyPlus years, not weeks, and of larger buildings: a year costs "
         "about 50 times a week's EnergyPlus run, so multiply those times by about 50."), "",
    ]
    out = Path(args.out)
    atomic_write_text(out, "\n".join(lines))
    atomic_write_text(out.with_suffix(".json"), json.dumps(figures, indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
