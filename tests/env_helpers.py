"""What the environment tests share: an env's step in C held against its numpy path."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np


def assert_c_step_is_the_numpy_step(make: Callable[[], gym.Env], actions: np.ndarray, seed: int = 0) -> None:
    """Two envs from `make`, one stepped with action arrays (the native backend's whole step in C,
    native/env_step.c), the other with the same actions as lists (BuildingTask's command, outcome and observe in
    numpy, the C building step): observations, rewards, flags and infos equal to 1e-12."""
    in_c, in_numpy = make(), make()
    assert in_c.unwrapped._backend.fused is not None, "this env has no step in C"
    obs_c, _ = in_c.reset(seed=seed)
    obs_n, _ = in_numpy.reset(seed=seed)
    for a in actions:
        step_c, step_n = in_c.step(a), in_numpy.step(a.tolist())
        for got, want in zip(step_c[:4], step_n[:4]):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
        info_c, info_n = step_c[4], step_n[4]
        assert info_c.keys() == info_n.keys() and info_c["action_clipped"] is info_n["action_clipped"]
        assert info_c["reward_terms"].keys() == info_n["reward_terms"].keys()
        for key in ("energy", "comfort_deviation"):
            np.testing.assert_allclose(info_c[key], info_n[key], rtol=1e-12, atol=1e-9)
        for key, value in info_n["reward_terms"].items():
            np.testing.assert_allclose(info_c["reward_terms"][key], value, rtol=1e-12, atol=1e-12)
        if step_c[3]:
            break
    np.testing.assert_array_equal(in_c.unwrapped.state, in_numpy.unwrapped.state)
