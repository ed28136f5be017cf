"""The EnergyPlus year behind a building's envelope data, its reports cached apart from what is made of them.

The run is free-floating (HVAC removed, internal gains on). A building EnergyPlus cannot float (a kitchen or a
data centre without its HVAC leaves EnergyPlus's temperature bounds) is run under ideal loads in its conditioned
zones instead (`FALLBACK`): the envelope data take from the run only what does not depend on its zone
temperatures (surfaces, constructions, the schedules of lights, equipment and occupants, infiltration flows
without a temperature term, the sky, the faces' sunlit fractions), so either run gives the same data.

The reports (eplusout.eio and the hourly means of the variables the envelope data need) are cached per
EnergyPlus version, model, weather, ground temperatures and the code of this module and the protocols: an edit
to the physics that turns them into envelope data then costs no EnergyPlus run.
"""

from __future__ import annotations

import hashlib
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bear_fmu.cache import atomic_write_bytes, cache_dir, cache_key, source_digest
from bear_fmu.energyplus.runner import EnergyPlusError, energyplus_version, run_energyplus, save_epjson

CACHE_NAMESPACE = "envelope-run"
FORMAT = "bear-fmu envelope run 1"  # bump when the stored reports change meaning
VARIABLES = (
    "Zone Total Internal Convective Heating Rate",
    "Zone Total Internal Radiant Heating Rate",
    "Zone Total Internal Visible Radiation Heating Rate",
    "Zone People Convective Heating Rate",
    "Zone People Radiant Heating Rate",
    "Zone People Total Heating Rate",
    "Zone People Occupant Count",
    "Zone Infiltration Mass Flow Rate",
    "Site Wind Speed",
    "Site Outdoor Air Drybulb Temperature",
    "Site Sky Temperature",
    "Site Outdoor Air Barometric Pressure",
    "Zone Outdoor Air Wind Speed",
)
SCHEDULE_VALUE = "Schedule Value"
SUNLIT = "Surface Outside Face Sunlit Fraction"
# EnergyPlus's sunlit fraction of each sun-exposed face (its shadows of the building itself and of the shading
# surfaces) scales the beam and circumsolar light of the faces something shades (the shares of their isotropic sky
# and horizon they still see come from the surfaces' vertices, bear_fmu.model.shading).
PROTOCOL = "free-float"
FALLBACK = "ideal-loads"  # at the protocols' default 20 / 24 C, where EnergyPlus cannot float the building
HOURS = 8760


class EnvelopeExtractionError(ValueError):
    """EnergyPlus's reports lack something the envelope physics needs; the message says what."""


@dataclass(frozen=True)
class RunReports:
    """What the envelope data need of one EnergyPlus year: eplusout.eio's text, hourly means by variable and key,
    the protocol it ran under ("free-float", or FALLBACK) and why it fell back (empty if it did not)."""

    eio: str
    hourly: dict[str, dict[str, np.ndarray]]
    protocol: str = PROTOCOL
    fallback_reason: str = ""

    def to_bytes(self) -> bytes:
        """The reports as a compressed npz (hourly arrays a0, a1, ...; their variable and key, and the rest, as
        JSON: zip member names cannot hold every character of an EnergyPlus name)."""
        names = [[v, k] for v, keyed in self.hourly.items() for k in keyed]
        meta = {"format": FORMAT, "eio": self.eio, "protocol": self.protocol, "fallback_reason": self.fallback_reason,
                "names": names, "variables": list(self.hourly)}
        arrays = {f"a{i}": self.hourly[v][k] for i, (v, k) in enumerate(names)}
        buffer = io.BytesIO()
        np.savez_compressed(buffer, meta=np.array(json.dumps(meta)), **arrays)
        return buffer.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes) -> RunReports:
        """Reports from `to_bytes`; ValueError if they are of another format."""
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            meta = json.loads(str(npz["meta"]))
            if meta.get("format") != FORMAT:
                raise ValueError(f"envelope run reports of format {meta.get('format')!r}, not {FORMAT!r}")
            hourly: dict[str, dict[str, np.ndarray]] = {v: {} for v in meta["variables"]}
            for i, (variable, key) in enumerate(meta["names"]):
                hourly[variable][key] = npz[f"a{i}"]
        return cls(meta["eio"], hourly, meta["protocol"], meta["fallback_reason"])


def run_model(model: dict[str, Any], protocol: str, ground12: list[float], period: str, schedules: list[str]
              ) -> dict[str, Any]:
    """The model under `protocol` ("free-float" or FALLBACK) with the outputs the envelope data need."""
    from bear_fmu.energyplus.protocols import Period, Protocol, transform

    run = transform(model, Protocol(protocol), Period.parse(period), 3600.0, ground12, list(VARIABLES)).model
    for name in schedules:
        run["Output:Variable"][f"BEAR SCHEDULE {name}"] = {"key_value": name, "variable_name": SCHEDULE_VALUE,
                                                           "reporting_frequency": "Timestep"}
    run["Output:Variable"]["BEAR SUNLIT"] = {"key_value": "*", "variable_name": SUNLIT,
                                             "reporting_frequency": "Timestep"}
    run["Output:Constructions"] = {"Output:Constructions 1": {"details_type_1": "Constructions",
                                                              "details_type_2": "Materials"}}
    # Vertices: what shades a face's sky (`envelope.shading_geometry`).
    run["Output:Surfaces:List"] = {"Output:Surfaces:List 1": {"report_type": "DetailsWithVertices"}}
    # The protocol writes the CSV alone; the eio (surfaces, constructions) and the table report are needed too.
    run["OutputControl:Files"]["OutputControl:Files 1"].update(output_eio="Yes", output_tabular="Yes")
    run["Output:Table:SummaryReports"] = {"Output:Table:SummaryReports 1": {"reports": [
        {"report_name": "EnvelopeSummary"}]}}
    run["OutputControl:Table:Style"] = {"OutputControl:Table:Style 1": {"column_separator": "HTML",
                                                                        "unit_conversion": "None"}}
    return run


def run_year(model: dict[str, Any], weather: Path, ground12: list[float], work: Path, schedules: list[str], *,
             period: str = "01-01:12-31", progress: bool = True) -> tuple[Path, str, str]:
    """Run the model free-floating in `work`, else under FALLBACK; (output folder, protocol, why it fell back).

    The output folder holds eplusout.eio, eplustbl.htm (Envelope Summary) and eplusout.csv. EnergyPlusError
    (with both runs' reasons) if neither runs.
    """
    reason = ""
    for protocol in (PROTOCOL, FALLBACK):
        folder = work / ("run" if protocol == PROTOCOL else f"run-{protocol}")
        run_file = save_epjson(run_model(model, protocol, ground12, period, schedules), folder / "envelope.epJSON")
        try:
            return run_energyplus(run_file, weather, folder, progress=progress), protocol, reason
        except EnergyPlusError as error:
            if protocol == FALLBACK:
                raise EnergyPlusError(f"EnergyPlus runs this model neither free-floating ({reason}) nor under "
                                      f"ideal loads ({_why(error)})", model=error.model, returncode=error.returncode,
                                      err_lines=error.err_lines, err_path=error.err_path) from error
            reason = _why(error)
    raise AssertionError("unreachable: the loop returns or raises")


def _why(error: EnergyPlusError) -> str:
    """A failed run's reason in a line: its first Severe/Fatal line, else its message's first line."""
    return next((line.strip() for line in error.err_lines if line.strip()), str(error).splitlines()[0])


def read_hourly(csv_path: Path, variables: tuple[str, ...], n_hours: int = HOURS) -> dict[str, dict[str, np.ndarray]]:
    """Hourly means (the run's zone timesteps averaged per hour) of variables by key, from eplusout.csv."""
    from bear_fmu.energyplus.protocols import read_output

    table = read_output(csv_path)
    out: dict[str, dict[str, np.ndarray]] = {v: {} for v in variables}
    for name, key in table.columns:
        if name in out:
            values = table[(name, key)].to_numpy(dtype=float)
            if values.size % n_hours:
                raise EnvelopeExtractionError(f"{name} [{key}]: {values.size} values are not whole hours of a {n_hours}-hour "
                                   "year")
            out[name][key] = values.reshape(n_hours, -1).mean(axis=1)
    return out


def _path(model_sha: str, weather_sha: str, ground12: list[float], schedules: list[str]) -> Path:
    """Where the reports of a run live in the cache."""
    from bear_fmu.energyplus import protocols, runner

    facts = json.dumps({"ground": ground12, "schedules": schedules}, sort_keys=True)
    variant = (f"r{source_digest(__file__, protocols, runner)}-w{weather_sha[:16]}-"
               f"f{hashlib.sha256(facts.encode()).hexdigest()[:12]}")
    return cache_dir() / CACHE_NAMESPACE / f"{cache_key(energyplus_version(), model_sha, variant)}.npz"


def load_reports(model: dict[str, Any], model_sha: str, weather: Path, weather_sha: str, ground12: list[float],
                 schedules: list[str], work: Path, *, cache: bool = True, progress: bool = True) -> RunReports:
    """The reports of the model's year in the weather (`run_year` in `work`), from the cache or run and cached.

    model_sha, weather_sha: the files' sha256 (the cache key); schedules: the schedules whose hourly values are
    wanted (ventilation and openings).
    """
    path = _path(model_sha, weather_sha, ground12, schedules)
    if cache:
        try:
            return RunReports.from_bytes(path.read_bytes())
        except (FileNotFoundError, ValueError, KeyError, OSError):
            pass  # missing, corrupt or of another format: the run is the only source
    out, protocol, reason = run_year(model, weather, ground12, work, schedules, progress=progress)
    reports = RunReports((out / "eplusout.eio").read_text(errors="replace"),
                         read_hourly(out / "eplusout.csv", VARIABLES + (SCHEDULE_VALUE, SUNLIT)), protocol, reason)
    if cache:
        atomic_write_bytes(path, reports.to_bytes())
    return reports
