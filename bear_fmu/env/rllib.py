"""Training on RLlib (the `ray` extra): PPO on the environments of one EnvConfig, sent as env_config data.

Each env runner rebuilds the environment from `EnvConfig.to_dict()` data (`make_env`): a MixedBearEnv (a
(building, weather) pair drawn per episode; RLlib vectorises it) or, with `vector=True`, one BearVectorEnv of
all the runner's envs stepped as one batch (one building; the config's weathers dealt round the envs). The
runners are `BatchEnvRunner`s: RLlib's single-agent runner, recording the envs' steps a batch at a time.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np

from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.env.env_runner import ENV_STEP_FAILURE
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
from ray.rllib.env.single_agent_episode import SingleAgentEpisode
from ray.rllib.env.utils.infinite_lookback_buffer import InfiniteLookbackBuffer
from ray.rllib.utils.metrics import WEIGHTS_SEQ_NO
from ray.rllib.utils.numpy import convert_to_numpy
from ray.rllib.utils.torch_utils import convert_to_torch_tensor

from .config import EnvConfig
from .mixed import MixedBearEnv
from .vector import BearVectorEnv


RLLIB_ENV = "bear_fmu/RLlib-v0"  # the name `make_env` is registered under with RLlib


def make_env(env_config: Mapping[str, Any]) -> MixedBearEnv | BearVectorEnv:
    """RLlib's env creator: its env_config (EnvConfig data; "num_envs" added by RLlib for a vector entry point)."""
    data = dict(env_config)
    num_envs = data.pop("num_envs", None)
    config = EnvConfig.from_dict(data)
    if num_envs is None:
        return MixedBearEnv(config)
    weathers = config.weather if isinstance(config.weather, tuple) else (config.weather,)
    return BearVectorEnv(num_envs, config.with_(weather=tuple(weathers[i % len(weathers)] for i in range(num_envs))))


def ppo_config(config: EnvConfig, *, workers: int = 2, envs_per_worker: int = 1, vector: bool = False,
               rollout_steps: int = 48, minibatch: int = 48, epochs: int = 2, lr: float = 3e-4,
               seed: int = 0) -> Any:
    """An RLlib PPOConfig on `config`: `workers` env runners of `envs_per_worker` envs each, rollout_steps steps
    per env and runner per iteration (the train batch is workers * envs_per_worker * rollout_steps)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    if workers < 0 or envs_per_worker < 1 or rollout_steps < 1:
        raise ValueError(f"workers >= 0, envs_per_worker >= 1 and rollout_steps >= 1, got {workers}, "
                         f"{envs_per_worker}, {rollout_steps}")
    if vector and isinstance(config.building, tuple):
        raise ValueError("vector=True steps one building (BearVectorEnv): a mix of buildings needs vector=False")
    register_env(RLLIB_ENV, make_env)
    batch = max(1, workers) * envs_per_worker * rollout_steps
    # The env clips commands to [-1, 1] itself (and reports it): RLlib's per-env action normalising is left out.
    return (PPOConfig()
            .environment(RLLIB_ENV, env_config=config.to_dict(), normalize_actions=False, clip_actions=False)
            .env_runners(env_runner_cls=BatchEnvRunner, num_env_runners=workers,
                         num_envs_per_env_runner=envs_per_worker, rollout_fragment_length=rollout_steps,
                         gym_env_vectorize_mode="vector_entry_point" if vector else "sync")
            .training(train_batch_size_per_learner=batch, minibatch_size=min(minibatch, batch), num_epochs=epochs,
                      lr=lr)
            .debugging(seed=seed))


class BatchEnvRunner(SingleAgentEnvRunner):
    """RLlib's single-agent env runner, recording its vector env's steps a batch at a time.

    RLlib's runner takes every env step through its connector pipelines and adds each env's step to its episode
    one by one: about 60 us an env step here, twice what a BearVectorEnv of 64 envelope buildings costs itself.
    Where the pipelines are RLlib's defaults, the module is stateless, actions are neither normalised nor
    clipped by RLlib and no callback watches single steps, this runner does that work once per batch: the
    module's forward pass on all observations, its action distribution's sample and log-probability (the calls
    RLlib's GetActions makes, so the same random numbers), one env step, and each env's steps added to its
    episode when its chunk ends. Its episodes equal those of RLlib's runner (tests/test_ray.py), so the learner
    trains on the same data; a sample of whole episodes, or any other configuration, is RLlib's own loop.
    """

    def _batched(self) -> bool:
        """Whether this runner's configuration lets a batch stand for its envs' single steps (see the class)."""
        cfg = self.config
        return (cfg._env_to_module_connector is None and cfg._module_to_env_connector is None
                and not cfg.normalize_actions and not cfg.clip_actions and self.module is not None
                and not self.module.is_stateful() and cfg.callbacks_on_episode_step is None
                and all(type(c).on_episode_step is RLlibCallback.on_episode_step for c in self._callbacks))

    def _sample(self, *, num_timesteps: int | None = None, num_episodes: int | None = None, explore: bool,
                random_actions: bool = False, force_reset: bool = False) -> list[SingleAgentEpisode]:
        """RLlib's sampling of num_timesteps env steps (or num_episodes episodes), the batch's way where it may."""
        if num_timesteps is None or not self._batched():
            return super()._sample(num_timesteps=num_timesteps, num_episodes=num_episodes, explore=explore,
                                   random_actions=random_actions, force_reset=force_reset)
        if force_reset or self._needs_initial_reset:
            self._reset_envs_and_episodes(explore)
        episodes, fresh, obs = self._ongoing()
        steps: list[tuple] = []  # per step: observations, actions, rewards, terminateds, truncateds, infos, extra
        begin = np.zeros(self.num_envs, dtype=int)  # each env's first step not yet in its episode
        done: list[SingleAgentEpisode] = []
        ts = 0
        runners = self.config.num_env_runners or 1
        while ts < num_timesteps:
            if random_actions:
                actions, extra = self.env.action_space.sample(), {}
            else:
                t = (self.num_env_steps_sampled_lifetime // runners + ts) * runners
                actions, extra = self._act(obs, explore, t)
            results = self._try_env_step(actions)
            if results == ENV_STEP_FAILURE:  # RLlib's loop: the ongoing episodes are dropped, the envs reset
                ts, steps = 0, []
                begin[:] = 0
                self._reset_envs_and_episodes(explore)
                episodes, fresh, obs = self._ongoing()
                continue
            obs, rewards, terminateds, truncateds, infos = results
            k = len(steps)
            steps.append((obs, actions, rewards, terminateds, truncateds, infos, extra))
            ts += int(np.count_nonzero(~fresh))
            for i in np.flatnonzero(fresh):
                episodes[i].add_env_reset(observation=obs[i], infos=infos[i])
                begin[i] = k + 1
                self._make_on_episode_callback("on_episode_start", i, episodes)
            ended = ~fresh & (np.asarray(terminateds) | np.asarray(truncateds))
            for i in np.flatnonzero(ended):
                self._add_steps(episodes[i], steps[begin[i]:], i)
                self._make_on_episode_callback("on_episode_end", i, episodes)
                done.append(episodes[i].to_numpy() if self.episodes_to_numpy else episodes[i])
                self._new_episode(i, episodes)
            fresh = ended
        self._last_obs = obs
        for i in np.flatnonzero(~fresh):
            self._add_steps(episodes[i], steps[begin[i]:], i)
        # As RLlib's loop ends: the done episodes and the ongoing chunks returned, the chunks continued.
        self._done_episodes_for_metrics.extend(done)
        continuations = [e.cut(len_lookback_buffer=self.config.episode_lookback_horizon) for e in episodes]
        ongoing = []
        for e in episodes:
            if e.t == 0:
                continue
            e.validate()
            self._ongoing_episodes_for_metrics[e.id_].append(e)
            ongoing.append(e.to_numpy() if self.episodes_to_numpy else e)
        self._ongoing_episodes = continuations
        self._log_env_steps(metric=self._metrics_num_env_steps_sampled, num_steps=ts)
        self._increase_sampled_metrics(ts, len(done))
        return done + ongoing

    def _ongoing(self) -> tuple[list[SingleAgentEpisode], np.ndarray, np.ndarray]:
        """(the ongoing episodes, which of them are fresh, the observations the module acts on): a fresh episode's
        env ended its last one at the last step, so the next step resets it (next-step autoreset) and the new
        episode starts with that step's observation; the module acts on the last one it saw meanwhile."""
        episodes = self._ongoing_episodes
        fresh = np.array([not e.is_reset for e in episodes])
        obs = np.stack([self._last_obs[i] if f else e.get_observations(-1)
                        for i, (e, f) in enumerate(zip(episodes, fresh))])
        return episodes, fresh, obs

    def _act(self, obs: np.ndarray, explore: bool, t: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(actions, the module's other outputs per env) for a batch of observations: RLlib's default pipelines'
        work (NumpyToTensor, the forward pass, GetActions, TensorToNumpy) on the whole batch."""
        module = self.module
        batch = convert_to_torch_tensor({Columns.OBS: obs})
        if explore:
            out = self._forward("forward_exploration", batch, t=t)
            dist_cls = module.get_exploration_action_dist_cls()
        else:
            out = self._forward("forward_inference", batch)
            dist_cls = module.get_inference_action_dist_cls()
        if Columns.ACTIONS not in out:
            dist = dist_cls.from_logits(out[Columns.ACTION_DIST_INPUTS])
            if not explore:
                dist = dist.to_deterministic()
            out[Columns.ACTIONS] = dist.sample()
            if Columns.ACTION_LOGP not in out:
                out[Columns.ACTION_LOGP] = dist.logp(out[Columns.ACTIONS])
        out = convert_to_numpy(out)
        return out.pop(Columns.ACTIONS), out

    def _forward(self, name: str, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        """The module's forward pass `name`: TorchRLModule's puts the module in eval mode at every call (a walk
        over its layers, longer than the pass itself for a small net); left in eval mode here (the runner's
        module is never trained), its inner pass `_name` is the same computation."""
        module = self.module
        if getattr(type(module), name) is not getattr(TorchRLModule, name):
            return getattr(module, name)(batch, **kwargs)
        if module.training:
            module.eval()
        return getattr(module, f"_{name}")(batch, **kwargs)

    def _add_steps(self, episode: SingleAgentEpisode, steps: list[tuple], i: int) -> None:
        """Add env i's steps to its episode, as that many `add_env_step` calls would."""
        if not steps:
            return
        # The buffers hold lists until the episode is numpy'ized: their extend appends item by item
        episode.observations.data.extend([s[0][i] for s in steps])
        episode.actions.data.extend([s[1][i] for s in steps])
        episode.rewards.data.extend([s[2][i] for s in steps])
        episode.infos.data.extend([s[5][i] for s in steps])
        extra = {key: [s[6][key][i] for s in steps] for key in steps[0][6]}
        extra[WEIGHTS_SEQ_NO] = [self._weights_seq_no] * len(steps)
        for key, values in extra.items():
            if key in episode.extra_model_outputs:
                episode.extra_model_outputs[key].data.extend(values)
            else:
                episode.extra_model_outputs[key] = InfiniteLookbackBuffer(values)
        episode.t += len(steps)
        last = steps[-1]
        episode.is_terminated, episode.is_truncated = last[3][i], last[4][i]
        episode._last_added_observation, episode._last_added_infos = last[0][i], last[5][i]
        episode._last_step_time = time.perf_counter()
        if episode._start_time is None:
            episode._start_time = episode._last_step_time


def train(algo: Any, iterations: int) -> Iterator[dict[str, float]]:
    """Run `iterations` PPO iterations; a learning-curve row each: iteration, env_steps (lifetime),
    episode_return_mean (NaN before an episode ends), time_s (since the first)."""
    t0 = time.perf_counter()
    for i in range(1, iterations + 1):
        result = algo.train()
        runners = result.get("env_runners", {})
        yield {"iteration": i, "env_steps": float(result.get("num_env_steps_sampled_lifetime", 0.0)),
               "episode_return_mean": float(runners.get("episode_return_mean", np.nan)),
               "time_s": time.perf_counter() - t0}


def module_policy(algo: Any) -> Callable[[np.ndarray], np.ndarray]:
    """The trained policy as a callable obs -> action, deterministic: the Gaussian's mean (clipped to [-1, 1])
    for a Box, each zone's most likely level for MultiDiscrete."""
    import torch
    from gymnasium import spaces

    module = algo.get_module()
    space = module.action_space
    m = int(np.prod(space.shape))

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            out = module.forward_inference({"obs": torch.as_tensor(np.asarray(obs, dtype=np.float32)[None])})
        inputs = out["action_dist_inputs"][0].numpy()
        if isinstance(space, spaces.MultiDiscrete):
            return inputs.reshape(m, -1).argmax(axis=1)
        return np.clip(inputs[:m], -1.0, 1.0).astype(np.float32)

    return act
