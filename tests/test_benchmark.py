"""The speed table's quick mode runs end to end and produces every row (no timing is asserted)."""

from __future__ import annotations

import json

from bear_fmu import benchmark


def test_quick_benchmark_produces_every_row(tmp_path):
    assert benchmark.main(["--quick", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "benchmark.json").read_text())
    rows = data["rows"]
    keys = {(r["section"], r["case"], r["metric"]) for r in rows}
    for building, zones in (("OfficeSmall", 6), ("OfficeMedium", 18)):
        case = f"{building} ({zones} zones)"
        assert ("model", case, "model step") in keys
        for n in benchmark.BATCH_SIZES:
            assert ("model", case, f"batch of {n}") in keys
        for runtime in benchmark.RUNTIMES:
            fmu_rows = [r for r in rows if r["section"] == "fmu" and r["case"] == f"{case}, {runtime}"]
            assert len(fmu_rows) == 2
            assert any(r["section"] == "fmu vs energyplus" and r["case"] == f"{case}, {runtime}" for r in rows)
        assert any(r["section"] == "energyplus" and r["case"].startswith(building) for r in rows)
        for metric in ("native env step", "fmu env step", *(f"vector env of {n}, per env step"
                                                             for n in benchmark.VECTOR_SIZES)):
            assert ("env", case, metric) in keys
        assert ("model", case, "C step") in keys
        envelope = [r for r in rows if r["section"] == "envelope" and r["case"].startswith(f"{building} ")]
        assert {r["metric"] for r in envelope} == {"model step with node heat", "C step with node heat",
                                                  "C step at a new step size (its first step)", "native env step",
                                                  *(f"vector env of {n}" for n in benchmark.ENVELOPE_VECTOR_SIZES),
                                                  *(f"hourly week through simulate_fmu ({r})"
                                                    for r in benchmark.ENVELOPE_RUNTIMES),
                                                  *(f"FMPy step, all inputs set, all outputs read ({r})"
                                                    for r in benchmark.ENVELOPE_RUNTIMES),
                                                  *(f"FMU's first step at a new step size ({r})"
                                                    for r in benchmark.ENVELOPE_RUNTIMES),
                                                  "FMPy's own cost of the hourly week (the c FMU's doStep not called)"}
    for n in benchmark.SCALING_ZONES:
        assert ("scaling", f"grid, {n} zones", "model step") in keys
        assert ("scaling", f"grid, {n} zones", "FMU step (pythonfmu)") in keys
    harness = [r for r in rows if r["section"] == "harness"]
    assert [r["metric"] for r in harness] == ["EnergyPlus 25.2 week (uncached)", "ideal controller, week and spin-up",
                                              *(f"controller + FMU run + metrics, week ({r})"
                                                for r in benchmark.ENVELOPE_RUNTIMES)]
    assert {r["case"] for r in harness} == {"OfficeSmall (6 zones), envelope, ideal loads at 900 s"}
    eplus = harness[0]["median"]
    assert all(r["ratio"] == r["median"] / eplus and r["ratio_to"] == benchmark.HARNESS_RATIO for r in harness[1:])
    assert "SSE2 (the x86-64 baseline)" in data["environment"]["c_step"]  # nothing beyond it without a check
    assert any(r["section"] == "memory" for r in rows)
    assert all(r["median"] > 0 or r["section"] == "memory" for r in rows)
    # Step rows carry their ratio to the original BEAR's step; the Markdown shows the same figures.
    step_rows = [r for r in rows if r["unit"] == "us" and r["section"] in ("model", "fmu", "env", "envelope")]
    assert step_rows and all(r["ratio"] == benchmark.BEAR_STEP_US / r["median"] for r in step_rows)
    md = (tmp_path / "benchmark.md").read_text()
    assert all(f"{r['median']:.4g}" in md for r in rows)
