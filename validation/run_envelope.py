"""Measure the "envelope" physics beside BEAR-classic against EnergyPlus: validation/results/envelope/.

Run as `python validation/run_envelope.py` from the project root (`--jobs N` processes, default 2; `--quick`
for OfficeSmall in Hot_Dry only). Five buildings x three climates x three protocols (free-float,
free-float-no-gains, hourly; ideal-loads at 20/24 C, every 15 minutes, its energy statistics hourly), one year,
the first 7 days left out of every metric, each
through the FMU (FMPy) under both physics: the validation harness's sweep (`bear_fmu.validation.sweep`),
with its traces, inputs, ideal controller and metrics (see `bear_fmu.validation.compare`). Like EnergyPlus,
the FMU first runs the period's first day (its inputs, schedules and sun) as many times as EnergyPlus's warm-up
of that run did, from EnergyPlus's 23 C in every zone. Under the envelope physics the FMU plays the
building's own hourly schedules (lights and equipment, off under -no-gains as in EnergyPlus; occupants;
infiltration; the sky's long-wave deficit) from `load_envelope_building` (one EnergyPlus run of the
free-floating model in that weather) and takes the trace's dni and dhi. Nothing is fitted to EnergyPlus.
Writes the harness's summary.csv/.json/.md and targets.md (the envelope rows against the issue's targets).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bear_fmu.cache import atomic_write_text
from bear_fmu.energyplus.protocols import Period
from bear_fmu.validation.cases import ENERGYPLUS_WARMUP
from bear_fmu.validation.sweep import Matrix, run_matrix, write_summary
from bear_fmu.weather import WEATHER_DIR_ENV
from fmu_build.builder import DEFAULT_RUNTIME, RUNTIMES

BUILDINGS = ("OfficeSmall", "OfficeMedium", "RetailStandalone", "SchoolPrimary", "Warehouse")
CLIMATES = ("Chicago", "Hot_Dry", "Hot_Humid")
PROTOCOLS = ("free-float", "free-float-no-gains", "ideal-loads")
RESULTS = ROOT / "validation" / "results" / "envelope"
# The ideal-loads cases step at 15 minutes, as EnergyPlus's prototypes run and control (4 zone timesteps an hour):
# the ideal controller holds each step's end in the band, so the two controls act on the same instants.
CONTROL_STEP = 900.0
TARGETS = {  # the targets per protocol: summary column -> (limit, aim); |value| for biases and errors
    "free-float": {"T_rmse": (2.0, 1.0), "T_bias": (1.0, None)},
    "free-float-no-gains": {"T_rmse": (1.5, 0.8)},
    "ideal-loads": {"heating_error_pct": (15.0, 10.0), "cooling_error_pct": (15.0, 10.0),
                    "load_hourly_cvrmse": (30.0, None)},
}
SWING = (0.7, 1.4)  # the daily swing ratio's target range, every protocol
MINOR_SHARE = 0.01  # a heating (cooling) load under 1 % of the cooling (heating) one has no relative target


def minor(row: dict, mode: str) -> bool:
    """Whether EnergyPlus's annual heating or cooling ("mode") of an ideal-loads row is under MINOR_SHARE of the
    other: too small beside it for a relative target."""
    other = "cooling" if mode == "heating" else "heating"
    return float(row[f"{mode}_eplus_kWh"]) <= MINOR_SHARE * float(row[f"{other}_eplus_kWh"])


def matrix(quick: bool = False, runtime: str = "pythonfmu") -> Matrix:
    """The committed matrix (or its quick OfficeSmall-in-Hot_Dry part), its FMUs of this runtime."""
    buildings, climates = (("OfficeSmall",), ("Hot_Dry",)) if quick else (BUILDINGS, CLIMATES)
    return Matrix(buildings, climates, PROTOCOLS, Period.parse("01-01:12-31"), physics=("envelope", "classic"),
                  spinup_days=ENERGYPLUS_WARMUP, control_step=CONTROL_STEP, runtime=runtime,
                  energy_warmup_days=7.0)  # as committed: the energy figures without the first week


def with_errors(table: pd.DataFrame) -> pd.DataFrame:
    """The summary with the annual heating and cooling errors in % of EnergyPlus's (NaN without any)."""
    out = table.copy()
    for mode in ("heating", "cooling"):
        e = out[f"{mode}_eplus_kWh"].astype(float)
        out[f"{mode}_error_pct"] = (100.0 * (out[f"{mode}_bear_kWh"].astype(float) - e) / e).where(e > 0)
    return out


def verdict(row: dict) -> str:
    """Which targets a row meets: 'aim' (the aims too), 'ok', or its misses; a load under MINOR_SHARE of the
    other has no relative target."""
    misses, aims = [], True
    for key, (limit, aim) in TARGETS[row["protocol"]].items():
        if key.endswith("error_pct") and minor(row, key.split("_")[0]):
            continue
        value = abs(row[key]) if key.endswith(("bias", "error_pct")) else row[key]
        if not np.isfinite(value):
            if key.endswith("error_pct"):  # EnergyPlus needed none of that energy: no relative error
                continue
            misses.append(f"{key}: no value (the run failed)")
            continue
        if value > limit:
            misses.append(f"{key} {row[key]:.2f} > {limit:g}")
        if aim is not None and value > aim:
            aims = False
    lo, hi = SWING
    if np.isfinite(row["swing_min"]) and (row["swing_min"] < lo or row["swing_max"] > hi):
        misses.append(f"swing {row['swing_min']:.2f}..{row['swing_max']:.2f} outside {lo:g}..{hi:g}")
    return "; ".join(misses) if misses else ("aim" if aims else "ok")


def targets_markdown(table: pd.DataFrame, command: str) -> str:
    """The envelope physics against the issue's targets, BEAR-classic beside it."""
    def f(value: float, digits: int = 2) -> str:
        return "" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"

    def swing(r: dict) -> str:
        return f"{f(r['swing_min'])}..{f(r['swing_max'])}" if np.isfinite(r["swing_min"]) else ""

    lines = [
        "# Envelope physics and BEAR-classic against EnergyPlus 25.2: the targets", "",
        (f"Reproduce: `{command}`. Through the FMU (FMPy), the validation harness's metrics (summary.md): one "
         "year, hourly, first 7 days left out, all zones pooled, error = FMU - EnergyPlus (K); swing: FMU / "
         "EnergyPlus mean within-day standard deviation, min..max over the zones that float; ideal loads at "
         "20/24 C: annual heating and cooling error (%), hourly CV(RMSE) of the total sensible load (%). "
         "`targets`: the envelope row against the issue's limits (`aim`: its aims met too)."), "",
        ("Targets: free-float RMSE <= 2.0 K (aim 1.0), |bias| <= 1 K; no gains RMSE <= 1.5 K (aim 0.8); ideal "
         "loads heating and cooling within +-15 % (aim 10 %) where the load exceeds 1 % of the other, load CV(RMSE) "
         "<= 30 %; swing ratio 0.7..1.4."), "",
        ("| building | climate | protocol | physics | RMSE | bias | max abs | swing | heat E+ MWh | heat % | "
         "cool E+ MWh | cool % | load CV % | targets |"), "|" + "---|" * 14]
    for r in table.to_dict("records"):
        if isinstance(r.get("error"), str):
            lines.append(f"| {r['building']} | {r['climate']} | {r['protocol']} | {r['physics']} | failed: "
                         f"{r['error']} |" + " |" * 9)
            continue
        lines.append(f"| {r['building']} | {r['climate']} | {r['protocol']} | {r['physics']} | {f(r['T_rmse'])} | "
                     f"{f(r['T_bias'])} | {f(r['T_max_abs'], 1)} | {swing(r)} | "
                     f"{f(r['heating_eplus_kWh'] / 1000.0, 1)} | {f(r['heating_error_pct'], 1)} | "
                     f"{f(r['cooling_eplus_kWh'] / 1000.0, 1)} | {f(r['cooling_error_pct'], 1)} | "
                     f"{f(r['load_hourly_cvrmse'], 1)} | {r['targets']} |")
    env = table[(table["physics"] == "envelope") & table["error"].isna()]
    lines += ["", "## Envelope physics over all cases", ""]
    for label in PROTOCOLS:
        sub = env[env["protocol"] == label]
        if len(sub):
            met = sub["targets"].isin(["ok", "aim"]).sum()
            lines.append(f"- {label}: {met} of {len(sub)} cases meet every target; RMSE "
                         f"{sub['T_rmse'].min():.2f}..{sub['T_rmse'].max():.2f} K (median {sub['T_rmse'].median():.2f}), "
                         f"bias {sub['T_bias'].min():+.2f}..{sub['T_bias'].max():+.2f} K, swing "
                         f"{sub['swing_min'].min():.2f}..{sub['swing_max'].max():.2f}.")
    return "\n".join(lines) + "\n"


def run_targets(matrix: Matrix, out: Path, jobs: int, command: str, judge: Callable[[dict], str],
                markdown: Callable[[pd.DataFrame, str], str],
                combine: Callable[[pd.DataFrame], pd.DataFrame] | None = None) -> int:
    """Run a matrix through the harness (BEAR's weather files from the shared folder beside the project, where it
    is), judge each row that ran (`judge`: its targets' verdict), write the summary and targets.md (`markdown`);
    the exit code: 1 if a case failed. combine: the table to write from the matrix's rows (earlier rows beside
    them, say); the summary is written once, after it, so that a stopped run leaves the earlier one whole."""
    shared_weather = ROOT.parent / "shared" / "weather"
    if shared_weather.is_dir():
        os.environ.setdefault(WEATHER_DIR_ENV, str(shared_weather))
    table = run_matrix(matrix, out, jobs=jobs, reports=False, command=command, summary=False)
    if combine is not None:
        table = combine(table)
    write_summary(table, out, matrix, command)
    table = with_errors(table)
    table["targets"] = [judge(r) if not isinstance(r["error"], str) else "" for r in table.to_dict("records")]
    atomic_write_text(out / "targets.md", markdown(table, command))
    failed = int(table["error"].notna().sum())
    print(f"{len(table)} comparisons, {failed} failed; {out.name}/targets.md and summary.md")
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    """Run the matrix through the harness; write its summary and targets.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2, help="parallel processes (default 2)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="output folder (default validation/results/envelope)")
    parser.add_argument("--quick", action="store_true", help="OfficeSmall, Hot_Dry only")
    parser.add_argument("--runtime", default=DEFAULT_RUNTIME, choices=RUNTIMES,
                        help="the FMUs' runtime (default pythonfmu, as committed)")
    args = parser.parse_args(argv)
    command = ("python validation/run_envelope.py" + (" --quick" if args.quick else "")
               + ("" if args.runtime == DEFAULT_RUNTIME else f" --runtime {args.runtime}"))
    return run_targets(matrix(args.quick, args.runtime), args.out, args.jobs, command,
                       lambda r: verdict(r) if r["physics"] == "envelope" else "", targets_markdown)


if __name__ == "__main__":
    sys.exit(main())
