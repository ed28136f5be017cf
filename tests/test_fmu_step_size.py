"""The FMU's result does not depend on its communication step through its embedded inputs (issue 12, item 6)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from bear_fmu.model import ModelSettings
from bear_fmu.native import c_library
from bear_fmu.validation.step_size import fmu_zones, hourly_zones
from fmu_build.builder import fmu_for

START_S = 181 * 86400.0  # 1 July 00:00
STOP_S = START_S + 3 * 86400.0
BOUND_K = 0.2  # issue 12: within 0.2 K at 3600 s against 60 s in every occupied zone
RUNTIMES = ["pythonfmu", pytest.param("c", marks=pytest.mark.skipif(c_library() is None, reason="no C compiler"))]


def _fmu(physics: str, runtime: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fmu_for("OfficeSmall", "Chicago", ModelSettings(physics=physics), runtime=runtime)


def _difference(physics: str, runtime: str, steps: tuple[float, float] = (3600.0, 60.0)) -> tuple[float, np.ndarray]:
    """The largest difference (K) over OfficeSmall's occupied zones between runs at the two steps, and which
    zones are occupied (all where the physics has no schedules)."""
    fmu = _fmu(physics, runtime)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        names, busy = fmu_zones("OfficeSmall", "Chicago", physics)
    a, b = (hourly_zones(fmu, len(names), START_S, STOP_S, step) for step in steps)
    return float(np.abs(a - b)[:, busy].max()), busy


@pytest.mark.parametrize("runtime", RUNTIMES)
@pytest.mark.parametrize("physics", ["paper", "classic"])
def test_the_hourly_and_minutely_runs_agree(physics, runtime):
    """A free-floating OfficeSmall (its embedded Chicago weather ramped over each step) gives the same hourly zone
    temperatures stepping by 3600 s and by 60 s, within 0.2 K (in fact to round-off: the hold is exact)."""
    difference, busy = _difference(physics, runtime)
    assert busy.all() and difference <= BOUND_K


@pytest.mark.parametrize("runtime", RUNTIMES)
def test_the_envelope_hourly_and_minutely_runs_agree(runtime):
    """Under the envelope physics (its films, long-wave, airflows and occupants ramped over each step between the
    start state's and the predicted end state's) 3600 s and 60 s agree within the bound in every occupied zone;
    holding them at the start state gave 0.25 K."""
    difference, busy = _difference("envelope", runtime)
    assert 0 < busy.sum() < len(busy)  # the attic holds nobody
    assert difference <= BOUND_K


@pytest.mark.parametrize("runtime", RUNTIMES)
def test_any_number_of_step_sizes(runtime):
    """Two days in 300 steps of as many sizes (a variable-step master) end where the hourly run ends: the hold
    makes the paper physics' result independent of the partition, and no size is refused or rebuilt slowly
    (each new one costs n exponentials; more than the 64 kept are dropped, least recently used first)."""
    from bear_fmu.fmu import FmuStepper

    fmu = _fmu("paper", runtime)
    outputs = [f"zone[{i + 1}].T" for i in range(6)]
    sizes = np.random.default_rng(12).uniform(1.0, 2.0, 300)
    sizes *= 2 * 86400.0 / sizes.sum()
    with FmuStepper(fmu, outputs=outputs, start_time=START_S) as fmu_run:
        for h in sizes[:-1]:
            fmu_run.step(float(h))
        # the last step lands on the hour exactly, as the hourly run's does
        varied = fmu_run.step(START_S + 2 * 86400.0 - fmu_run.time).copy()
    hourly = hourly_zones(fmu, 6, START_S, START_S + 2 * 86400.0, 3600.0)[-1]
    assert len(np.unique(sizes)) == 300
    np.testing.assert_allclose(varied, hourly, rtol=0, atol=1e-9)
