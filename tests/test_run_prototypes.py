"""validation/run_prototypes.py's merge: a run of some buildings beside the committed rows of the others."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "validation"))

import run_prototypes  # noqa: E402

COMMITTED = ROOT / "validation" / "results" / "prototypes"


@pytest.fixture(scope="module")
def committed() -> pd.DataFrame:
    """The committed matrix's rows, as summary.json holds them."""
    return pd.DataFrame(json.loads((COMMITTED / "summary.json").read_text()))


def test_merge_puts_a_run_back_in_matrix_order(committed: pd.DataFrame) -> None:
    """One building's rows run again (changed) and merged with the others' in any order: the matrix's order back,
    that building's rows replaced, every other row as it was."""
    building = committed["building"].iloc[len(committed) // 2]
    run = committed[committed["building"] == building].copy()
    run["T_rmse"] = run["T_rmse"] + 1.0
    others = committed[committed["building"] != building].iloc[::-1]  # any order in, the matrix's out
    table = run_prototypes.merged(others, run)
    assert table[["building", "climate", "protocol"]].values.tolist() == \
        committed[["building", "climate", "protocol"]].values.tolist()
    mine = table["building"] == building
    assert (table.loc[mine, "T_rmse"].to_numpy() == run["T_rmse"].to_numpy()).all()
    pd.testing.assert_frame_equal(table[~mine].reset_index(drop=True),
                                  committed[committed["building"] != building].reset_index(drop=True))


def test_merged_summary_writes_as_committed(committed: pd.DataFrame, tmp_path: Path) -> None:
    """The merged table through the harness's own summary writer: the committed summary.csv's values again."""
    from bear_fmu.validation.sweep import write_summary

    first = committed["building"].iloc[0]
    table = run_prototypes.merged(committed[committed["building"] != first], committed[committed["building"] == first])
    write_summary(table, tmp_path, run_prototypes.matrix(tuple(dict.fromkeys(table["building"]))), "")
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "summary.csv"), pd.read_csv(COMMITTED / "summary.csv"),
                                  check_exact=False, atol=2e-4)


def test_command_names_what_the_table_covers() -> None:
    """All 16: the plain command; a half: --only; else the buildings in the matrix's order."""
    every = run_prototypes.DEVELOPMENT + run_prototypes.HELD_OUT
    assert run_prototypes.command_for(set(every)) == "python validation/run_prototypes.py"
    assert run_prototypes.command_for(set(run_prototypes.HELD_OUT)).endswith("--only held-out")
    assert run_prototypes.command_for({"Hospital", "OfficeSmall"}).endswith("--buildings OfficeSmall,Hospital")


def test_merge_without_an_earlier_summary_says_so(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """--merge into a folder with no summary.json: a usage error naming the file, nothing run."""
    with pytest.raises(SystemExit) as info:
        run_prototypes.main(["--buildings", "Warehouse", "--merge", "--out", str(tmp_path)])
    assert info.value.code == 2
    assert "--merge needs the summary.json of an earlier run" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
