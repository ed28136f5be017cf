"""A matrix of validation cases run in parallel processes, with a progress bar, into one summary table."""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import sys
import tempfile
import traceback
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm import tqdm

from bear_fmu.cache import atomic_write_bytes, atomic_write_text, entry_path, source_digest
from bear_fmu.validation.cases import ENERGYPLUS_WARMUP, PHYSICS, Case, run_case
from bear_fmu.validation.protocol_steps import Steps, check_seconds, check_steps, step_for
from bear_fmu.energyplus.protocols import Period, Protocol

# Columns of the summary, in order (energy columns only for ideal-loads cases).
SUMMARY_COLUMNS = (
    "building", "climate", "protocol", "physics", "T_rmse", "T_mae", "T_bias", "T_max_abs",
    "heating_eplus_kWh", "heating_bear_kWh", "cooling_eplus_kWh", "cooling_bear_kWh",
    "heating_monthly_nmbe", "heating_monthly_cvrmse", "cooling_monthly_nmbe", "cooling_monthly_cvrmse",
    "heating_hourly_nmbe", "heating_hourly_cvrmse", "cooling_hourly_nmbe", "cooling_hourly_cvrmse",
    "load_hourly_nmbe", "load_hourly_cvrmse", "swing_min", "swing_max", "band_miss_K",
    "worst_zone", "worst_zone_rmse", "worst_zone_bias",
    "weather", "period", "step_s", "warmup_days", "spinup_days", "zones", "bear_seconds", "energyplus_seconds", "error",
)
ENGINES = ("local", "ray")  # where the cases run: this machine's processes, or Ray tasks
ROWS_NAMESPACE = "case-rows"  # cache namespace: a finished case's summary rows, so that a stopped sweep resumes

METHOD = [
    ("How: EnergyPlus runs each model with its HVAC removed (free-float; -no-gains also switches lights and plug "
    "loads off) or replaced by unlimited ideal loads in every zone that had a thermostat (ideal-loads). Both "
    "simulators get the same monthly ground temperatures (BEAR's table for its cities, else the EPW header). "
    "The FMU, through FMPy, gets EnergyPlus's step-mean weather, occupants and activity, and under the paper's "
    "physics lights + equipment heat as Q_other (BEAR-classic: none, as BEAR); it starts from EnergyPlus's "
    "first zone temperatures. Under the envelope physics the FMU plays the building's own schedules of lights, "
    "equipment (off under -no-gains) and occupants, with dni and dhi. Under ideal-loads an ideal controller (the "
    "native model, solved per step for the heat that keeps each conditioned zone in the band) drives the FMU. "
    "Swing: model / EnergyPlus mean within-day standard deviation, min..max over the zones that float (under "
    "ideal loads, those without a thermostat). Case reports: cases/<case>/report.md."),
]


@dataclass(frozen=True)
class Matrix:
    """Buildings x climates x protocol labels, each case run under every physics."""

    buildings: tuple[str, ...]
    climates: tuple[str, ...]
    protocols: tuple[str, ...]
    period: Period
    physics: tuple[str, ...] = PHYSICS
    step: float = 3600.0  # s: the step of the protocols that `steps` and `control_step` leave
    warmup_days: float = 7.0
    heating: float = 20.0
    cooling: float = 24.0
    spinup_days: int | str = 0  # Case.spinup_days
    control_step: float | None = None  # s: the step of the protocols with HVAC that `steps` leaves (None: `step`)
    runtime: str = "pythonfmu"  # the FMUs' runtime (Case.runtime)
    energy_warmup_days: float = 0.0  # days left out of the energy figures (Case.energy_warmup_days)
    ground: tuple[float, ...] | str | None = None  # Case.ground
    u_values: tuple[float, ...] | None = None  # Case.u_values
    steps: Steps = ()  # (protocol label or name, s): a protocol's own step (protocol_steps), before the others

    def __post_init__(self) -> None:
        check_seconds(self.step, "for every protocol")
        if self.control_step is not None:
            check_seconds(self.control_step, "of the protocols with HVAC")
        check_steps(self.steps, self.protocols)

    def step_of(self, protocol: Protocol) -> float:
        """The step of a protocol's cases (s)."""
        own = step_for(self.steps, protocol.label)
        if own is not None:
            return own
        controlled = protocol.name != "free-float"
        return self.control_step if controlled and self.control_step is not None else self.step

    def protocol_steps(self) -> dict[str, float]:
        """Each protocol label's step (s), in the matrix's order."""
        return {label: self.step_of(Protocol.from_label(label)) for label in self.protocols}

    def cases(self) -> list[Case]:
        """The cases, buildings outermost."""
        cases = []
        for b, w, p in itertools.product(self.buildings, self.climates, self.protocols):
            protocol = Protocol.from_label(p, self.heating, self.cooling)
            cases.append(Case(b, w, protocol, self.period, self.step_of(protocol), self.physics, self.warmup_days,
                              self.spinup_days, self.runtime, self.energy_warmup_days, self.ground, self.u_values))
        return cases


@dataclass
class CaseOutcome:
    """What a worker returns for one case: its summary rows (an error row per physics if it failed) and its
    report folder's files (path relative to the folder -> bytes), so that no file system need be shared."""

    rows: list[dict[str, Any]]
    files: dict[str, bytes]


def _case_base(case: Case) -> dict[str, Any]:
    """The summary columns that name a case (model and weather files by name only, never a user's path)."""
    weather = Path(case.weather).name if case.weather.lower().endswith(".epw") else case.weather  # a name may hold "/"
    return {"building": Path(case.building).name, "climate": weather,
            "protocol": case.protocol.label, "period": str(case.period), "step_s": case.step,
            "warmup_days": case.warmup_days, "spinup_days": case.spinup_days}


def error_rows(case: Case, message: str) -> list[dict[str, Any]]:
    """A failed case's rows: one per physics, with the error."""
    return [{**_case_base(case), "physics": p, "error": message} for p in case.physics]


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """A digest of every source file of the package and of the FMU builder: what a case's numbers depend on
    besides its inputs (the trace and the case), so that rows cached by other code are never served."""
    import fmu_build

    roots = (Path(__file__).resolve().parents[1], Path(fmu_build.__file__).resolve().parent)
    return source_digest(*sorted(p for root in roots for p in root.rglob("*") if p.suffix in {".py", ".c", ".h"}))


def rows_key(case: Case) -> str | None:
    """The cache key of a case's summary rows: its trace's key, the code's digest and the case itself; None for a
    case whose rows are not cached (same-control, whose control is made afresh)."""
    from bear_fmu.validation.traces import TraceRequest, trace_dir

    if case.protocol.name == "same-control":
        return None
    trace = trace_dir(TraceRequest(case.building, case.weather, case.protocol, case.period, case.step, case.ground))
    return f"{trace.name}-c{code_digest()}-{hashlib.sha256(repr(case).encode()).hexdigest()[:16]}"


def run_one(case: Case, reports: bool, figures: bool, cache: bool) -> CaseOutcome:
    """A worker: one case's summary rows and (if `reports`) its report files, made in a folder of its own. With
    `cache` and no reports, a case that ran to its end before with the same code and trace is not run again."""
    base = _case_base(case)
    try:
        key = rows_key(case) if cache and not reports else None
    except Exception:  # noqa: BLE001 -- a case that cannot even be named fails below, with its own message
        key = None
    if key is not None:
        try:
            return CaseOutcome(json.loads(entry_path(ROWS_NAMESPACE, key).read_text(encoding="utf-8")), {})
        except (FileNotFoundError, ValueError):
            pass
    with tempfile.TemporaryDirectory(prefix="bear-fmu-case-") as tmp:
        folder = Path(tmp)
        try:
            result = run_case(case, folder if reports else None, cache=cache, figures=figures, export_trace=False)
        except Exception as exc:  # noqa: BLE001 -- one failed case must not sink the sweep: its row says why
            message = "".join(traceback.format_exception_only(type(exc), exc)).strip()
            return CaseOutcome(error_rows(case, message), {})
        files = {str(f.relative_to(folder)): f.read_bytes() for f in sorted(folder.rglob("*")) if f.is_file()}
    rows = []
    for c in result.comparisons:
        row = {**base, **c.summary(), "climate": base["climate"], "protocol": case.protocol.label}
        rows.append({k: row.get(k) for k in SUMMARY_COLUMNS})
    if key is not None:  # only a case that ran to its end: a failure is tried again next time
        atomic_write_text(entry_path(ROWS_NAMESPACE, key), json.dumps(rows, default=float))
    return CaseOutcome(rows, files)


def _local_outcomes(cases: list[Case], jobs: int, reports: bool, figures: bool, cache: bool
                    ) -> Iterator[tuple[int, CaseOutcome]]:
    """(index, outcome) of each case as the local processes finish them."""
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {pool.submit(run_one, c, reports, figures, cache): k for k, c in enumerate(cases)}
        for future in as_completed(futures):
            yield futures[future], future.result()


def run_matrix(matrix: Matrix, out: str | Path, *, jobs: int = 2, reports: bool = True, figures: bool = True,
               cache: bool = True, command: str = "", engine: str = "local", address: str | None = None,
               summary: bool = True) -> pd.DataFrame:
    """Run every case, write summary.csv/.json/.md in `out` unless not `summary` (and case reports under
    out/cases/ if `reports`); returns the summary table, cases in matrix order. `command`: how to rerun it.

    engine "local": `jobs` processes of this machine; "ray": each case a Ray task (`ray_sweep`) on the cluster
    at `address` (None: a local one of `jobs` CPUs, or the one this process has already joined).
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    if address is not None and engine != "ray":
        raise ValueError("an address is a Ray cluster's: it needs engine='ray'")
    out = Path(out)
    cases = matrix.cases()
    if engine == "ray":
        from bear_fmu.validation.ray_sweep import ray_outcomes

        outcomes = ray_outcomes(cases, jobs, reports, figures, cache, address)
    else:
        outcomes = _local_outcomes(cases, jobs, reports, figures, cache)
    results: list[list[dict[str, Any]]] = [[] for _ in cases]
    for k, outcome in tqdm(outcomes, total=len(cases), desc="validation", unit="case", file=sys.stderr):
        results[k] = outcome.rows
        for name, data in outcome.files.items():
            atomic_write_bytes(out / "cases" / cases[k].label / name, data)
    table = pd.DataFrame([row for rows in results for row in rows], columns=list(SUMMARY_COLUMNS))
    if summary:
        write_summary(table, out, matrix, command)
    return table


def _cell(value: Any, digits: int) -> str:
    """A Markdown table cell: numbers rounded, missing values blank."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def summary_markdown(table: pd.DataFrame, matrix: Matrix, command: str = "") -> str:
    """The summary as Markdown: a temperature table and an energy table."""
    lines = ["# BEAR FMU against EnergyPlus: summary", "",
             (f"Period {matrix.period}, step "
              + ", ".join(f"{step:g} s ({label})" for label, step in matrix.protocol_steps().items())
              + f", first {matrix.warmup_days:g} days left out of the temperature metrics, "
             + (f"{matrix.energy_warmup_days:g} of the energy" if matrix.energy_warmup_days else
                "the energy over the whole period")
             + f"; ideal loads at {matrix.heating:g} / {matrix.cooling:g} C. Temperatures in degC, "
             "error = FMU - EnergyPlus, over all zones and steps. Energy in MWh (zone multipliers applied); "
             "NMBE and CV(RMSE) in %, ASHRAE Guideline 14 style (EnergyPlus as the measurement, p = 1; "
             "positive NMBE: BEAR under-predicts); load: heating + cooling per hour."), ""]
    if matrix.spinup_days == ENERGYPLUS_WARMUP:
        lines += [("Spin-up: the FMU first runs the period's first day's inputs (its schedules, sun and weather) as "
                   "many times as EnergyPlus's warm-up of the case's run did, from EnergyPlus's 23 C in every zone "
                   "(column spinup_days)."), ""]
    elif matrix.spinup_days:
        lines += [(f"Spin-up: the FMU first runs the period's first day's inputs (its schedules, sun and weather) "
                   f"{matrix.spinup_days} times, as EnergyPlus's warm-up does, from EnergyPlus's first zone "
                   "temperatures."), ""]
    if command:
        lines += [f"Reproduce: `{command}`", ""]
    files = table.dropna(subset=["weather"]).drop_duplicates("climate")
    if len(files):
        lines += ["Weather: " + "; ".join(f"{r.climate}: {r.weather}" for r in files.itertuples()) + ".", ""]
    lines += METHOD + [""]
    temp_cols = ["building", "climate", "protocol", "physics", "T_rmse", "T_mae", "T_bias", "T_max_abs"]
    lines += ["## Zone temperature", "", "| " + " | ".join(temp_cols) + " | swing |",
              "|" + "---|" * (len(temp_cols) + 1)]
    for r in table.to_dict("records"):
        swing = "" if _cell(r["swing_min"], 2) == "" else f"{_cell(r['swing_min'], 2)}..{_cell(r['swing_max'], 2)}"
        lines.append("| " + " | ".join(_cell(r[c], 2) for c in temp_cols) + f" | {swing} |")
    energy = table[table["heating_eplus_kWh"].notna()]
    if len(energy):
        cols = ["building", "climate", "protocol", "physics", "heat E+", "heat BEAR", "cool E+", "cool BEAR",
                "heat NMBE m", "heat CV m", "cool NMBE m", "cool CV m", "heat NMBE h", "heat CV h",
                "cool NMBE h", "cool CV h", "load CV h"]
        keys = ["heating_monthly_nmbe", "heating_monthly_cvrmse", "cooling_monthly_nmbe", "cooling_monthly_cvrmse",
                "heating_hourly_nmbe", "heating_hourly_cvrmse", "cooling_hourly_nmbe", "cooling_hourly_cvrmse",
                "load_hourly_cvrmse"]
        lines += ["", "## Energy under the same setpoints (m: monthly, h: hourly)", "",
                  "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        for r in energy.to_dict("records"):
            mwh = [_cell(r[k] / 1000.0, 1) for k in ("heating_eplus_kWh", "heating_bear_kWh", "cooling_eplus_kWh",
                                                      "cooling_bear_kWh")]
            cells = [str(r[c]) for c in cols[:4]] + mwh + [_cell(r[k], 0) for k in keys]
            lines.append("| " + " | ".join(cells) + " |")
    failed = table[table["error"].notna()]
    if len(failed):
        lines += ["", "## Failed cases", ""]
        lines += [f"- {r['building']} {r['climate']} {r['protocol']} {r['physics']}: {r['error']}"
                  for r in failed.to_dict("records")]
    return "\n".join(lines) + "\n"


def write_summary(table: pd.DataFrame, out: Path, matrix: Matrix, command: str = "") -> None:
    """summary.csv, summary.json and summary.md in `out`."""
    atomic_write_text(out / "summary.csv", table.to_csv(index=False, float_format="%.4f"))
    records = json.loads(table.to_json(orient="records", double_precision=6))
    atomic_write_text(out / "summary.json", json.dumps(records, indent=1))
    atomic_write_text(out / "summary.md", summary_markdown(table, matrix, command))
