"""All 16 prototypes under the "envelope" physics against EnergyPlus, a held-out half apart: validation/results/prototypes/.

Run as `python validation/run_prototypes.py` from the project root (`--jobs N` processes, default 2; `--only
development` or `--only held-out` for one half; `--buildings A,B --merge` runs those and keeps the other
buildings' rows of the summary already in `--out`). The 16 ASHRAE 90.1-2019 prototypes x BEAR's Very_Hot_Humid
(Honolulu), Hot_Dry (Tucson), Cool_Humid (Buffalo) and Subarctic/Arctic (Fairbanks) x free-float (hourly) and
ideal loads at 20/24 C (every 15 minutes, the prototypes' zone timestep), one year after a spin-up as
EnergyPlus's warm-up, the first 7 days left out of every metric, through the self-contained FMU (the c runtime, whose rows
equal the pythonfmu runtime's: validation/results/envelope/runtimes.md). The validation harness's sweep, its
traces, ideal controller and metrics, as `validation/run_envelope.py`; nothing fitted to EnergyPlus.

The split, fixed before any physics was changed for this matrix: DEVELOPMENT, the buildings the physics has been
developed against (the five of validation/results/envelope and the three whose errors issue 14 diagnosed),
and HELD_OUT, the other eight, run only to report. Every prototype is EnergyPlus's Denver (5B) model file: a
climate changes the weather, not the constructions (as BEAR, which used its Tucson files everywhere).
Writes the harness's summary.csv/.json/.md and targets.md (every row against the issue's targets, each half
and the whole counted apart).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "validation"))

from run_envelope import MINOR_SHARE, SWING, TARGETS, minor, run_targets, verdict  # noqa: E402

from bear_fmu.energyplus.protocols import Period  # noqa: E402
from bear_fmu.validation.cases import ENERGYPLUS_WARMUP  # noqa: E402
from bear_fmu.validation.sweep import Matrix  # noqa: E402

DEVELOPMENT = ("OfficeSmall", "OfficeMedium", "RetailStandalone", "SchoolPrimary", "Warehouse", "HotelSmall",
               "ApartmentHighRise", "OutPatientHealthCare")
HELD_OUT = ("ApartmentMidRise", "Hospital", "HotelLarge", "OfficeLarge", "RestaurantFastFood", "RestaurantSitDown",
            "RetailStripmall", "SchoolSecondary")
HALVES = {"development": DEVELOPMENT, "held-out": HELD_OUT}
CLIMATES = ("Very_Hot_Humid", "Hot_Dry", "Cool_Humid", "Subarctic/Arctic")
PROTOCOLS = ("free-float", "ideal-loads")
RESULTS = ROOT / "validation" / "results" / "prototypes"
STEPS = (("free-float", 3600.0), ("ideal-loads", 900.0))  # s: ideal loads at the prototypes' own zone timestep
SHARE = 0.9  # the share of all rows that must meet every target


def matrix(buildings: tuple[str, ...]) -> Matrix:
    """The matrix of these buildings: every climate and protocol, envelope physics, c runtime FMUs."""
    return Matrix(buildings, CLIMATES, PROTOCOLS, Period.parse("01-01:12-31"), physics=("envelope",),
                  spinup_days=ENERGYPLUS_WARMUP, steps=STEPS, runtime="c", energy_warmup_days=7.0)


def _cell(value: float, digits: int = 2) -> str:
    """A number for the table, blank if missing."""
    return "" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"


def _error(row: dict, mode: str) -> str:
    """An annual energy error (%), in parentheses where the load is too small beside the other for a target."""
    text = _cell(row[f"{mode}_error_pct"], 1)
    return f"({text})" if text and minor(row, mode) else text


def _count(rows: pd.DataFrame) -> str:
    """'k of n rows (p %)' meeting every target."""
    met = int(rows["targets"].isin(["ok", "aim"]).sum())
    return f"{met} of {len(rows)} rows ({100.0 * met / max(len(rows), 1):.0f} %)"


def targets_markdown(table: pd.DataFrame, command: str) -> str:
    """Every row against the issue's targets, the development half and the held-out half apart."""
    lines = [
        "# The 16 prototypes under the envelope physics against EnergyPlus 25.2: the targets", "",
        (f"Reproduce: `{command}`. Through the c runtime's FMU, the validation harness's metrics (summary.md): one "
         "year after a spin-up as long as EnergyPlus's warm-up of each run (from its 23 C), hourly, the first 7 days "
         "left out, all zones pooled, error = FMU - EnergyPlus (K); swing: FMU / EnergyPlus mean within-day standard "
         "deviation, min..max over the zones that float; ideal loads at 20/24 C every 15 minutes: annual heating and "
         "cooling error (%; in parentheses where EnergyPlus's load is under 1 % of the other: no target), hourly "
         "CV(RMSE) of the total sensible load (%); worst zone: the zone of the largest RMSE, its RMSE / bias (K)."),
        "",
        (f"Targets: free-float RMSE <= {TARGETS['free-float']['T_rmse'][0]:g} K (aim "
         f"{TARGETS['free-float']['T_rmse'][1]:g}), |bias| <= {TARGETS['free-float']['T_bias'][0]:g} K; ideal loads "
         f"heating and cooling within +-{TARGETS['ideal-loads']['heating_error_pct'][0]:g} % (aim "
         f"{TARGETS['ideal-loads']['heating_error_pct'][1]:g} %) where the load exceeds {100 * MINOR_SHARE:g} % of "
         f"the other, load CV(RMSE) <= {TARGETS['ideal-loads']['load_hourly_cvrmse'][0]:g} %; swing ratio "
         f"{SWING[0]:g}..{SWING[1]:g} in every zone that floats; at least {100 * SHARE:g} % of all rows meeting every "
         "target. Every prototype is EnergyPlus's Denver (5B) model file: the climate changes the weather only."), "",
        "## Rows meeting every target", "",
        "| set | free-float | ideal loads | all |", "|---|---|---|---|"]
    sets = [(name, table[table["building"].isin(buildings)]) for name, buildings in HALVES.items()]
    for name, rows in sets + [("whole", table)]:
        cells = [_count(rows[rows["protocol"] == p]) for p in PROTOCOLS] + [_count(rows)]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    for name, rows in sets:
        lines += ["", f"## {name.capitalize()} ({', '.join(HALVES[name])})", "",
                  ("| building | climate | protocol | RMSE | bias | max abs | swing | heat E+ MWh | heat % | "
                   "cool E+ MWh | cool % | load CV % | worst zone | targets |"), "|" + "---|" * 14]
        for r in rows.to_dict("records"):
            if isinstance(r.get("error"), str):
                lines.append(f"| {r['building']} | {r['climate']} | {r['protocol']} | failed: {r['error']} |"
                             + " |" * 10)
                continue
            swing = f"{_cell(r['swing_min'])}..{_cell(r['swing_max'])}" if np.isfinite(r["swing_min"]) else ""
            worst = f"{r['worst_zone']} ({_cell(r['worst_zone_rmse'])} / {_cell(r['worst_zone_bias'])})"
            lines.append(
                f"| {r['building']} | {r['climate']} | {r['protocol']} | {_cell(r['T_rmse'])} | {_cell(r['T_bias'])} "
                f"| {_cell(r['T_max_abs'], 1)} | {swing} | {_cell(r['heating_eplus_kWh'] / 1000.0, 1)} | "
                f"{_error(r, 'heating')} | {_cell(r['cooling_eplus_kWh'] / 1000.0, 1)} | "
                f"{_error(r, 'cooling')} | {_cell(r['load_hourly_cvrmse'], 1)} | {worst} | "
                f"{r['targets']} |")
    return "\n".join(lines + cost_markdown(table)) + "\n"


def cost_markdown(table: pd.DataFrame) -> list[str]:
    """The harness's own cost of an ideal-loads year per building against EnergyPlus's year of the same case."""
    rows = table[(table["protocol"] == "ideal-loads") & table["bear_seconds"].notna()]
    lines = ["", "## The harness's cost: an ideal-loads year at 900 s", "",
             ("Per building, the median over its climates: the harness's own seconds (the ideal controller, the "
              "FMU's year with its spin-up, the metrics) against EnergyPlus's seconds for the same case's year, as "
              "recorded in the trace when EnergyPlus ran it (both with the matrix's other process beside them)."),
             "", "| building | zones | EnergyPlus s | harness s | harness / EnergyPlus |", "|---|---|---|---|---|"]
    slower = 0
    for building, group in rows.groupby("building", sort=False):
        eplus, bear = float(group["energyplus_seconds"].median()), float(group["bear_seconds"].median())
        slower += bear > eplus
        lines.append(f"| {building} | {group['zones'].iloc[0]} | {eplus:.0f} | {bear:.0f} | {bear / eplus:.2f} |")
    lines += ["", f"The harness is slower than EnergyPlus on {slower} of {rows['building'].nunique()} buildings."]
    return lines


def _buildings(text: str) -> tuple[str, ...]:
    """--buildings: a comma-separated list of the 16 prototypes."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in DEVELOPMENT + HELD_OUT]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown prototypes {unknown or text!r}; valid: "
                                         f"{', '.join(DEVELOPMENT + HELD_OUT)}")
    return names


def main(argv: list[str] | None = None) -> int:
    """Run the matrix through the harness; write its summary and targets.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2, help="parallel processes (default 2)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="output folder (default validation/results/prototypes)")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--only", choices=tuple(HALVES), help="one half of the buildings only")
    which.add_argument("--buildings", type=_buildings, help="these prototypes only (comma-separated)")
    parser.add_argument("--merge", action="store_true",
                        help="keep the other buildings' rows of the summary already in --out (theirs replaced)")
    args = parser.parse_args(argv)
    buildings = HALVES[args.only] if args.only else args.buildings or DEVELOPMENT + HELD_OUT
    earlier = None
    if args.merge:
        try:
            earlier = pd.DataFrame(json.loads((args.out / "summary.json").read_text()))
        except (OSError, ValueError) as error:
            parser.error(f"--merge needs the summary.json of an earlier run in {args.out}: {error}")
        earlier = earlier[~earlier["building"].isin(buildings)]
    covered = set(buildings) | (set(earlier["building"]) if earlier is not None else set())
    combine = None if earlier is None else lambda table: merged(earlier, table)
    return run_targets(matrix(buildings), args.out, args.jobs, command_for(covered), verdict, targets_markdown,
                       combine)


def command_for(buildings: set[str]) -> str:
    """The command that runs these buildings' matrix: all 16, one half, or a list in the matrix's order."""
    every = DEVELOPMENT + HELD_OUT
    if buildings == set(every):
        return "python validation/run_prototypes.py"
    half = next((name for name, members in HALVES.items() if buildings == set(members)), None)
    if half:
        return f"python validation/run_prototypes.py --only {half}"
    return f"python validation/run_prototypes.py --buildings {','.join(b for b in every if b in buildings)}"


def merged(earlier: pd.DataFrame, table: pd.DataFrame) -> pd.DataFrame:
    """Earlier rows of other buildings and a run's rows, in the matrix's order (buildings, climates, protocols)."""
    rows = pd.concat([earlier.reindex(columns=table.columns), table], ignore_index=True)
    rank = {name: k for k, name in enumerate(DEVELOPMENT + HELD_OUT)}
    key = pd.DataFrame({"b": rows["building"].map(rank), "c": rows["climate"].map(CLIMATES.index),
                        "p": rows["protocol"].map(PROTOCOLS.index)})
    return rows.loc[key.sort_values(["b", "c", "p"], kind="stable").index].reset_index(drop=True)


if __name__ == "__main__":
    sys.exit(main())
