"""The ASHRAE Standard 140 envelope cases through EnergyPlus and through the FMU: validation/ashrae140/results.md.

`python validation/ashrae140/run.py [--cases 600,900] [--physics envelope,paper,classic] [--runtime c]` runs each
case's model (validation/ashrae140/models, from `models.py`) in EnergyPlus 25.2 once (its hourly zone temperature
and ideal loads, and its site weather at each timestep, read by name from its SQLite output, cached per model,
weather, EnergyPlus version and this code), then steps the FMU of each physics through the year at EnergyPlus's
15-minute timestep on the weather EnergyPlus used: its site outdoor temperature, ground temperature and light of
each timestep, the value at the timestep's end and linear in between, so that the FMU holds each step's mean (the
FMU's embedded weather puts the file's hour-h row at (h - 1):00, BEAR's convention: an hour before EnergyPlus's
outdoor temperature of that row, half an hour before the middle of the hour its light is the mean of). An ideal
controller holds the conditioned zone in the case's hourly band, through the FMU itself (state saved,
a free step, a step with a probe heat, and the state restored: the heat that puts the zone's end-of-step
temperature on the band's bound, the step being affine in the heat). The FMU first runs the 25 days before
1 January (the year's December, the weather being cyclic), as a warm-up; the year's energy is over all of it.

Metrics as the standard reports them: annual heating and cooling (MWh), peak hourly heating and cooling (kW),
free-float hourly maximum, minimum and mean zone temperature (degC); the FMU's hourly temperature is the mean of its
states at the hour's four step ends, as EnergyPlus's hourly zone mean air temperature is of its timesteps' (each
the zone's temperature at the timestep's end, when one system timestep spans it). Ranges: ASHRAE 140-2020's, for
the cases the issue lists them (600, 900, 600FF, 900FF); the other cases are compared with EnergyPlus only.
"""

from __future__ import annotations

import argparse
import json
import os
import sqlite3
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

import models  # noqa: E402  (this folder's case models)

from bear_fmu.cache import atomic_write_text, cache_dir, sha256_file, source_digest  # noqa: E402
from bear_fmu.validation.traces import ALTITUDE_VARIABLE, SITE_VARIABLES, ghi_of  # noqa: E402

WEATHER = ROOT.parent / "shared" / "weather" / "725650TYCST.epw"
STEP = 900.0  # s: EnergyPlus's timestep in the models, and the FMU's control step
YEAR_S = 365 * 86400.0
WARMUP_S = 25 * 86400.0  # the FMU's warm-up before 1 January
PHYSICS = ("envelope", "paper", "classic")
PROBE_W = 1000.0  # W: the probe heat that measures a step's response to heat
HEATING, COOLING = "Zone Ideal Loads Zone Sensible Heating Energy", "Zone Ideal Loads Zone Sensible Cooling Energy"
TEMPERATURE = "Zone Mean Air Temperature"
WEATHER_INPUTS = ("T_out", "T_ground", "ghi", "dni", "dhi")  # the FMU's, from EnergyPlus's site variables
RESULTS = HERE / "results.md"
# ASHRAE 140-2020's ranges: metric -> (low, high). Annual heating and cooling: the standard's acceptance criteria
# (its Addendum b, Tables A3-1 to A3-4, as the Modelica Buildings library's BESTEST validation quotes them; 650's
# and 950's heating, nil by construction, left out). Free-floating temperatures: the reference programs' range
# (the issue quotes 600FF's and 900FF's; 650FF's and 950FF's as the same library gives them).
RANGES = {
    "600": {"heating_MWh": (3.75, 4.98), "cooling_MWh": (5.00, 6.83)},
    "610": {"heating_MWh": (3.61, 5.27), "cooling_MWh": (2.74, 6.03)},
    "620": {"heating_MWh": (3.67, 5.38), "cooling_MWh": (2.76, 5.19)},
    "630": {"heating_MWh": (3.69, 6.12), "cooling_MWh": (1.08, 4.42)},
    "640": {"heating_MWh": (1.58, 3.76), "cooling_MWh": (4.44, 6.86)},
    "650": {"cooling_MWh": (3.46, 5.88)},
    "900": {"heating_MWh": (1.04, 2.28), "cooling_MWh": (2.35, 2.60)},
    "910": {"heating_MWh": (1.56, 2.30), "cooling_MWh": (0.86, 2.00)},
    "920": {"heating_MWh": (2.55, 4.20), "cooling_MWh": (2.43, 3.08)},
    "930": {"heating_MWh": (2.75, 5.35), "cooling_MWh": (1.24, 2.64)},
    "940": {"heating_MWh": (0.22, 1.91), "cooling_MWh": (2.24, 3.14)},
    "950": {"cooling_MWh": (0.43, 1.52)},
    "960": {"heating_MWh": (2.00, 3.40), "cooling_MWh": (0.62, 1.81)},
    "600FF": {"T_max": (62.4, 68.4), "T_min": (-13.8, -9.9), "T_mean": (24.3, 26.1)},
    "650FF": {"T_max": (61.1, 66.8), "T_min": (-17.8, -16.7), "T_mean": (17.6, 18.9)},
    "900FF": {"T_max": (43.3, 46.0), "T_min": (0.6, 2.2), "T_mean": (24.5, 25.7)},
    "950FF": {"T_max": (36.1, 37.1), "T_min": (-13.4, -12.5), "T_mean": (14.4, 15.0)},
}
# EnergyPlus's annual heating and cooling (MWh) among ASHRAE 140-2020's example results (its informative Annex B8,
# Tables B8-1 and B8-2): what EnergyPlus gives on a faithful model of each case, a check of the models themselves.
STANDARD_ENERGYPLUS = {
    "600": (4.324, 6.027), "610": (4.375, 4.333), "620": (4.485, 4.060), "630": (4.784, 2.836),
    "640": (2.662, 5.763), "650": (0.0, 4.817), "900": (1.664, 2.489), "910": (1.956, 1.383),
    "920": (3.337, 2.731), "930": (3.994, 1.919), "940": (1.067, 2.424), "950": (0.0, 0.707),
    "960": (2.689, 0.907),
}
BASIC = ("600", "900", "600FF", "900FF")  # the issue's ten ranged metrics
LOADS = ("heating_MWh", "cooling_MWh", "peak_heating_kW", "peak_cooling_kW")
FREE_FLOAT = ("T_max", "T_min", "T_mean")
# Combined film coefficients of the standard (W/m2K), for the U-values the paper and classic physics need.
H_IN, H_OUT = 8.29, 29.3
WINDOW_U = 3.0  # W/m2K: the standard's double pane


def measured_zone(case: str) -> str:
    """The zone a case's metrics are of (960: the back zone; the sunspace floats)."""
    return "BACK ZONE" if case == "960" else "ZONE"


def model_path(case: str) -> Path:
    """The committed epJSON of a case."""
    return models.MODELS / f"{case}.epJSON"


def _sql_series(db: Path, variable: str, key: str, timestep: bool = False) -> np.ndarray:
    """The hourly (or timestep) values of one output variable and key from EnergyPlus's SQLite output, in time
    order."""
    frequency, count = ("Zone Timestep", round(YEAR_S / STEP)) if timestep else ("Hourly", 8760)
    with sqlite3.connect(db) as con:
        rows = con.execute(
            "SELECT d.Value FROM ReportData d JOIN ReportDataDictionary r "
            "ON d.ReportDataDictionaryIndex = r.ReportDataDictionaryIndex JOIN Time t ON d.TimeIndex = t.TimeIndex "
            "WHERE r.Name = ? AND upper(r.KeyValue) = ? AND r.ReportingFrequency = ? "
            "AND (t.WarmupFlag IS NULL OR t.WarmupFlag = 0) ORDER BY d.TimeIndex",
            (variable, key.upper(), frequency)).fetchall()
    values = np.array([r[0] for r in rows], dtype=float)
    if values.size != count:
        raise RuntimeError(f"{db.name}: {variable} [{key}] has {values.size} {frequency} values, not {count}")
    return values


def _energyplus_run(case: str) -> dict[str, Any]:
    """EnergyPlus's year of a case: hourly zone temperature (degC) and ideal heating and cooling (W), and the site
    weather of each timestep (`WEATHER_INPUTS`: degC, W/m2)."""
    from bear_fmu.energyplus.runner import load_epjson, run_energyplus, save_epjson

    model = load_epjson(model_path(case))
    zone = measured_zone(case)
    outputs = [(TEMPERATURE, "*")]
    if models.setpoints(case) is not None:
        outputs += [(HEATING, "*"), (COOLING, "*")]
    model["Output:Variable"] = {f"OUTPUT {i}": {"key_value": k, "variable_name": v, "reporting_frequency": "Hourly"}
                                for i, (v, k) in enumerate(outputs)}
    for v in (*SITE_VARIABLES.values(), ALTITUDE_VARIABLE):
        model["Output:Variable"][f"SITE {v}"] = {"key_value": "Environment", "variable_name": v,
                                                 "reporting_frequency": "Timestep"}
    with tempfile.TemporaryDirectory(prefix="bear-fmu-ashrae140-") as tmp:
        path = save_epjson(model, Path(tmp) / f"{case}.epJSON")
        run_energyplus(path, WEATHER, Path(tmp) / "run", progress=False)
        db = Path(tmp) / "run" / "eplusout.sql"
        out = {"T": _sql_series(db, TEMPERATURE, zone).tolist()}
        site = {name: _sql_series(db, v, "Environment", timestep=True) for name, v in SITE_VARIABLES.items()}
        site["ghi"] = ghi_of(site["dni"], site["dhi"], _sql_series(db, ALTITUDE_VARIABLE, "Environment", timestep=True))
        out["site"] = {name: site[name].tolist() for name in WEATHER_INPUTS}
        if models.setpoints(case) is not None:
            ideal = f"{zone} IDEAL LOADS"
            out["heating_W"] = (_sql_series(db, HEATING, ideal) / 3600.0).tolist()
            out["cooling_W"] = (_sql_series(db, COOLING, ideal) / 3600.0).tolist()
    return out


def energyplus_results(case: str, cache: bool = True) -> dict[str, Any]:
    """A case's EnergyPlus year (`_energyplus_run`), cached by model, weather, EnergyPlus version and this code."""
    from bear_fmu.energyplus.runner import energyplus_version

    key = "-".join([case, sha256_file(model_path(case))[:16], sha256_file(WEATHER)[:16],
                    energyplus_version(), source_digest(Path(__file__))])
    path = cache_dir() / "ashrae140" / f"{key}.json"
    if cache and path.is_file():
        return json.loads(path.read_text())
    out = _energyplus_run(case)
    atomic_write_text(path, json.dumps(out))
    return out


def u_values() -> tuple[float, ...]:
    """BEAR's seven U-values (W/m2K) of the light constructions with the standard's films, for paper and classic:
    [intwall, floor, outwall, roof, ceiling, groundfloor, window]."""
    def resistance(construction: str) -> float:
        total = 0.0
        for layer in models.CONSTRUCTIONS[construction]:
            if layer in models.NO_MASS:
                total += models.NO_MASS[layer]
            else:
                _, thickness, conductivity, _, _ = models.MATERIALS[layer]
                total += thickness / conductivity
        return total

    wall = 1.0 / (1 / H_IN + resistance("LIGHT WALL") + 1 / H_OUT)
    roof = 1.0 / (1 / H_IN + resistance("LIGHT ROOF") + 1 / H_OUT)
    common = 1.0 / (2 / H_IN + resistance("COMMON WALL"))
    ground = 1.0 / (1 / H_IN + resistance("LIGHT FLOOR"))
    return (common, ground, wall, roof, roof, ground, WINDOW_U)


def _band(case: str) -> tuple[np.ndarray, np.ndarray] | None:
    """Per step of the year (STEP) the heating and cooling setpoints (degC), or None when the case floats."""
    band = models.setpoints(case)
    if band is None:
        return None
    per_hour = round(3600.0 / STEP)
    hours = (np.arange(round(YEAR_S / STEP)) // per_hour) % 24
    return np.asarray(band[0])[hours], np.asarray(band[1])[hours]


def fmu_run(case: str, physics: str, site: dict[str, list[float]], runtime: str = "c") -> dict[str, Any]:
    """The FMU's year of a case under a physics on EnergyPlus's site weather (`energyplus_results`' "site"): hourly
    zone temperature (degC, the mean of the hour's end-of-step states) and HVAC heat (W, + heating)."""
    from bear_fmu.fmu import FmuStepper
    from bear_fmu.model import ModelSettings
    from bear_fmu.validation.compare import MAX_HEAT_FLOW
    from fmu_build import fmu_for

    band = _band(case)
    # a controlled case's FMU is built with unlimited heat (the FMU enforces the max_power it was built with)
    settings = ModelSettings(physics=physics, dt=STEP, u_values=None if physics == "envelope" else u_values(),
                             **({} if band is None else {"max_power": MAX_HEAT_FLOW}))
    fmu = fmu_for(str(model_path(case)), str(WEATHER), settings, runtime=runtime)
    zones = [z.upper() for z in models.case_model(case)["Zone"]]
    k = zones.index(measured_zone(case)) + 1
    inputs = [f"zone[{k}].Q_hvac"]
    if physics != "envelope":  # the envelope FMU plays the model's own gains; the others get them as Q_other
        gains = models.case_model(case).get("OtherEquipment", {})
        inputs += [f"zone[{zones.index(g['zone_or_zonelist_or_space_or_spacelist_name'].upper()) + 1}].Q_other"
                   for g in gains.values()]
    q_other = [200.0] * (len(inputs) - 1)
    # EnergyPlus's value of a timestep is the weather at its end, linear in between: the FMU holds each step's
    # mean, the mean of its start and end values (the year's first step starts at its last, the weather cyclic).
    at_end = np.column_stack([site[name] for name in WEATHER_INPUTS])
    weather = 0.5 * (at_end + np.roll(at_end, 1, axis=0))
    start = {"zone[1].T_start": 20.0, "use_embedded_weather": False}
    n = round(YEAR_S / STEP)
    warm = round(WARMUP_S / STEP)
    T = np.empty(n)
    q = np.zeros(n)
    with FmuStepper(fmu, inputs + list(WEATHER_INPUTS), [f"zone[{k}].T"], start_values=start,
                    start_time=YEAR_S - WARMUP_S) as stepper:
        for i in range(warm + n):
            heat = 0.0
            rest = q_other + weather[(i - warm) % n].tolist()  # the inputs after Q_hvac
            if band is not None:
                lo, hi = band[0][i % n], band[1][i % n]
                saved = stepper.get_state()
                free = float(stepper.step(STEP, [0.0] + rest)[0])
                if free < lo or free > hi:
                    stepper.set_state(saved)
                    probed = float(stepper.step(STEP, [PROBE_W] + rest)[0])
                    heat = ((lo if free < lo else hi) - free) / ((probed - free) / PROBE_W)
                    stepper.set_state(saved)
                    stepper.step(STEP, [heat] + rest)
            else:
                free = float(stepper.step(STEP, [0.0] + rest)[0])
            j = i - warm
            if j >= 0:
                T[j] = float(stepper.outputs[0])
                q[j] = heat
    per_hour = round(3600.0 / STEP)
    return {"T": T.reshape(-1, per_hour).mean(axis=1).tolist(), "q_W": q.reshape(-1, per_hour).mean(axis=1).tolist()}


def metrics(T: list[float], heating_W: list[float] | None, cooling_W: list[float] | None) -> dict[str, float]:
    """The standard's metrics of hourly zone temperatures (degC) and heating and cooling (W, both >= 0)."""
    if heating_W is None:
        t = np.asarray(T)
        return {"T_max": float(t.max()), "T_min": float(t.min()), "T_mean": float(t.mean())}
    h, c = np.asarray(heating_W), np.asarray(cooling_W)
    return {"heating_MWh": float(h.sum() * 3600.0 / 3.6e9), "cooling_MWh": float(c.sum() * 3600.0 / 3.6e9),
            "peak_heating_kW": float(h.max() / 1e3), "peak_cooling_kW": float(c.max() / 1e3)}


def case_rows(case: str, physics: tuple[str, ...], runtime: str, cache: bool = True) -> list[dict[str, Any]]:
    """One row per metric of a case: EnergyPlus's value, each physics' value, the standard's range where there is one (RANGES)."""
    eplus = energyplus_results(case, cache)
    reference = metrics(eplus["T"], eplus.get("heating_W"), eplus.get("cooling_W"))
    ours = {}
    for p in physics:
        run = fmu_run(case, p, eplus["site"], runtime)
        q = np.asarray(run["q_W"])
        ours[p] = metrics(run["T"], *((None, None) if "heating_W" not in eplus else
                                      (np.maximum(q, 0.0).tolist(), np.maximum(-q, 0.0).tolist())))
    standard = dict(zip(("heating_MWh", "cooling_MWh"), STANDARD_ENERGYPLUS.get(case, ())))
    return [{"case": case, "metric": m, "energyplus": reference[m], "range": RANGES.get(case, {}).get(m),
             "standard_energyplus": standard.get(m), **{p: ours[p][m] for p in physics}} for m in reference]


def _verdict(value: float, low_high: tuple[float, float] | None) -> str:
    """'in' or 'out' of a range, '' without one."""
    if low_high is None:
        return ""
    return "in" if low_high[0] <= value <= low_high[1] else "**out**"


def markdown(rows: list[dict[str, Any]], physics: tuple[str, ...], command: str) -> str:
    """The committed table: per case and metric EnergyPlus (and the standard's EnergyPlus result), each physics
    (difference to EnergyPlus) and verdicts."""
    head = ("| case | metric | range | E+ in the standard | EnergyPlus | "
            + " | ".join(f"{p} | {p} vs E+" for p in physics) + " |")
    lines = ["# ASHRAE Standard 140 envelope cases: the FMU against EnergyPlus 25.2 and the standard's ranges", "",
             f"Reproduce: `{command}` (EnergyPlus's years cached; see README.md). Weather: 725650TYCST.epw "
             "(Denver). Energy in MWh, peaks in kW (hourly), temperatures in degC; 'vs E+': the difference, in % of "
             "EnergyPlus's for energy and peaks, in K for temperatures; 'in'/'out': against the range where given "
             "(annual loads: ASHRAE 140-2020's acceptance criteria; free-floating temperatures: its reference "
             "programs' range); 'E+ in the standard': EnergyPlus's annual loads among the standard's example "
             "results (its Annex B8), for the models themselves.",
             "", head, "|" + "---|" * (5 + 2 * len(physics))]
    for r in rows:
        temperature = r["metric"].startswith("T_")
        rng = "" if r["range"] is None else f"{r['range'][0]:g} to {r['range'][1]:g}"
        standard = r.get("standard_energyplus")
        cells = [r["case"], r["metric"], rng, "" if standard is None else f"{standard:.2f}", f"{r['energyplus']:.2f}"]
        for p in physics:
            v = r[p]
            if temperature:
                diff = f"{v - r['energyplus']:+.2f} K"
            else:
                diff = "" if abs(r["energyplus"]) < 1e-9 else f"{100 * (v / r['energyplus'] - 1):+.1f} %"
            cells += [f"{v:.2f} {_verdict(v, r['range'])}".strip(), diff]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "## Verdicts", ""]
    ranged = [r for r in rows if r["range"] is not None]
    basic = [r for r in ranged if r["case"] in BASIC]

    def inside(source: str) -> str:
        count = [sum(1 for r in of if _verdict(r[source], r["range"]) == "in") for of in (basic, ranged)]
        return (f"{count[0]} of the {len(basic)} ranged metrics of {', '.join(BASIC)} (the issue's) inside the "
                f"standard's range, {count[1]} of all {len(ranged)}")

    for p in physics:
        energy = [r for r in rows if r["metric"] in ("heating_MWh", "cooling_MWh") and r["energyplus"] > 0.05]
        within = sum(1 for r in energy if abs(r[p] / r["energyplus"] - 1) <= 0.10)
        lines.append(f"- {p}: {inside(p)}; annual loads within 10 % of EnergyPlus's: {within} of {len(energy)} "
                     "(loads above 0.05 MWh)")
    lines.append(f"- EnergyPlus itself: {inside('energyplus')}")
    published = [r for r in rows if r.get("standard_energyplus") and r["standard_energyplus"] > 0.05]
    if published:
        off = [(100 * (r["energyplus"] / r["standard_energyplus"] - 1), r) for r in published]
        close = sum(1 for d, _ in off if abs(d) <= 2.0)
        far = ", ".join(f"{r['case']} {r['metric'].split('_')[0]} {d:+.1f} %" for d, r in off if abs(d) > 2.0)
        lines.append(f"- EnergyPlus on these models against the standard's EnergyPlus results: {close} of "
                     f"{len(published)} annual loads within 2 %" + (f" (beyond: {far})" if far else ""))
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the cases and write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(models.CASES), help="comma-separated cases (default all)")
    parser.add_argument("--physics", default=",".join(PHYSICS), help="comma-separated physics (default all three)")
    parser.add_argument("--runtime", default="c", help="the FMUs' runtime (default c)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="the table (default validation/ashrae140/results.md)")
    parser.add_argument("--no-cache", action="store_true", help="run EnergyPlus afresh")
    args = parser.parse_args(argv)
    if not WEATHER.is_file():
        print(f"the ASHRAE 140 weather file is missing: {WEATHER.name} (expected in ../shared/weather)",
              file=sys.stderr)
        return 1
    cases = tuple(c.strip() for c in args.cases.split(",") if c.strip())
    physics = tuple(p.strip() for p in args.physics.split(",") if p.strip())
    rows = [row for case in cases for row in case_rows(case, physics, args.runtime, not args.no_cache)]
    command = "python validation/ashrae140/run.py" + "".join(
        f" {flag} {value}" for flag, value, default in (("--cases", args.cases, ",".join(models.CASES)),
                                                        ("--physics", args.physics, ",".join(PHYSICS)),
                                                        ("--runtime", args.runtime, "c")) if value != default)
    atomic_write_text(args.out, markdown(rows, physics, command))
    atomic_write_text(args.out.with_suffix(".json"), json.dumps(rows, indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("BEAR_FMU_WEATHER_DIR", str(WEATHER.parent))
    raise SystemExit(main())
