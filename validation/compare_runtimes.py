"""Does the FMU runtime change the validation's rows? Two `run_envelope.py` summaries, row by row.

    python validation/run_envelope.py --out A                 # the pythonfmu FMUs (numpy step)
    python validation/run_envelope.py --runtime c --out B     # the self-contained FMUs (C step)
    python validation/compare_runtimes.py A B [--out validation/results/envelope/runtimes.md]

Temperatures (RMSE, MAE, bias, max error, K) must agree to 0.01 K and annual energies to 0.1 %; the table gives
the largest difference of each column and the verdict.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bear_fmu.cache import atomic_write_text  # noqa: E402

KEYS = ("building", "climate", "protocol", "physics")
KELVIN_COLUMNS = ("T_rmse", "T_mae", "T_bias", "T_max_abs")
ENERGY_COLUMNS = ("heating_bear_kWh", "cooling_bear_kWh")
KELVIN_LIMIT, ENERGY_LIMIT_PCT = 0.01, 0.1


def differences(a: pd.DataFrame, b: pd.DataFrame) -> pd.DataFrame:
    """Per compared column: the largest difference between the two summaries and where it is."""
    merged = a.merge(b, on=list(KEYS), suffixes=("_a", "_b"), validate="one_to_one")
    if len(merged) != len(a) or len(merged) != len(b):
        raise ValueError(f"the summaries hold different cases ({len(a)} and {len(b)} rows, {len(merged)} shared)")
    rows = []
    for col in KELVIN_COLUMNS + ENERGY_COLUMNS:
        x, y = merged[f"{col}_a"].astype(float), merged[f"{col}_b"].astype(float)
        if col in ENERGY_COLUMNS:
            base = x.abs().where(x.abs() > 0)
            diff = ((y - x).abs() / base * 100.0).fillna(0.0)
            unit, limit = "%", ENERGY_LIMIT_PCT
        else:
            diff, unit, limit = (y - x).abs(), "K", KELVIN_LIMIT
        worst = int(diff.to_numpy().argmax())
        case = "-".join(str(merged[k].iloc[worst]) for k in KEYS) if diff.max() > 0 else "(equal in every row)"
        rows.append({"column": col, "max difference": float(diff.max()), "unit": unit, "limit": limit,
                     "where": case, "verdict": "ok" if diff.max() <= limit else "over"})
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    """Compare two summaries; write the table; exit 1 if a difference is over its limit."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("first", type=Path, help="folder of the first run_envelope.py summary (pythonfmu)")
    parser.add_argument("second", type=Path, help="folder of the second (another runtime)")
    parser.add_argument("--out", type=Path, default=None, help="Markdown file for the table")
    args = parser.parse_args(argv)
    a, b = (pd.read_csv(folder / "summary.csv") for folder in (args.first, args.second))
    table = differences(a, b)
    lines = [f"# The FMU runtimes give the same validation rows ({len(a)} comparisons)", "",
             "`python validation/compare_runtimes.py A B` on `python validation/run_envelope.py --out A` and "
             "`python validation/run_envelope.py --runtime c --out B`.", "",
             "| column | max difference | unit | limit | where | verdict |", "|---|---:|---|---:|---|---|"]
    lines += [f"| {r['column']} | {r['max difference']:.2g} | {r['unit']} | {r['limit']:g} | {r['where']} | "
              f"{r['verdict']} |" for r in table.to_dict("records")]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out is not None:
        atomic_write_text(args.out, text)
    return 0 if (table["verdict"] == "ok").all() else 1


if __name__ == "__main__":
    sys.exit(main())
