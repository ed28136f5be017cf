"""The native step allocates nothing that stays: memory is flat over long runs."""

from __future__ import annotations

import tracemalloc

import numpy as np

from bear_fmu.model import BuildingModel, ModelSettings
from bear_fmu.model.grid import grid_building


def _growth(steps: int, **step_kwargs) -> tuple[int, int]:
    model = BuildingModel(grid_building(18), ModelSettings(full_occ=tuple([2.0] * 18)))
    stepper = model.stepper(3600.0)
    x = np.full(18, 21.0)
    out = np.empty(18)
    q = np.linspace(-1000, 1000, 18)
    for _ in range(100):  # warm-up: let caches and interned objects settle
        stepper.step(0.0, x, 10.0, 12.0, 300.0, q_air=q, activity=120.0, out=out, **step_kwargs)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for k in range(steps):
        x = stepper.step(0.0, x, 10.0 + (k % 24), 12.0, 300.0, q_air=q, activity=120.0, out=out, **step_kwargs)
    after, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return after - before, peak - before


# Less than one retained 18-value array (about 250 bytes): tracemalloc's own bookkeeping is a few dozen.
NO_ARRAY = 200
# Within a step numpy may hold a few scalars and a BLAS buffer; 10,000 kept arrays would be 2.5 MB.
TRANSIENT = 4096


def test_native_step_keeps_memory_flat():
    growth, peak = _growth(10_000)
    assert growth < NO_ARRAY and peak < TRANSIENT


def test_native_step_with_occupants_keeps_memory_flat():
    growth, peak = _growth(10_000, occupants=np.full(18, 1.0))
    assert growth < NO_ARRAY and peak < TRANSIENT


def test_batch_step_keeps_memory_flat():
    model = BuildingModel(grid_building(18))
    batch = model.stepper(3600.0)
    X = np.full((64, 18), 21.0)
    out = np.empty_like(X)
    for _ in range(10):
        batch.step(0.0, X, 10.0, 12.0, 300.0, activity=120.0, out=out)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for _ in range(2000):
        X = batch.step(0.0, X, 10.0, 12.0, 300.0, activity=120.0, out=out)
    after = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    assert after - before < NO_ARRAY
