"""Native runs of a building over a period: weather in, a table of zone temperatures out (degC at the edge)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .model import BuildingModel, BuildingSpec, ModelSettings
from .model.dynamics import simulate
from .native import stepper
from .weather import Weather, bear_inputs, resample_hourly

YEAR_START = pd.Timestamp("2001-01-01 00:00")  # a non-leap year: BEAR's TMY3 calendar


@dataclass(frozen=True)
class Period:
    """A span of a (non-leap) year: start as seconds since 1 January 00:00 and a length in seconds."""

    start_s: float
    length_s: float

    @classmethod
    def parse(cls, start: str = "01-01", days: float = 7.0) -> "Period":
        """A period from a start date 'MM-DD' and a length in days."""
        try:
            when = pd.Timestamp(f"2001-{start}")
        except ValueError as exc:
            raise ValueError(f"start must be a date MM-DD of a non-leap year, got {start!r}") from exc
        if not (np.isfinite(days) and days > 0):
            raise ValueError(f"days must be a positive number, got {days!r}")
        start_s = (when - YEAR_START).total_seconds()
        if start_s + days * 86400 > 365 * 86400:
            raise ValueError(f"{days} days from {start} run past 31 December")
        return cls(start_s, days * 86400.0)


def run_native(building: BuildingSpec, weather: Weather, settings: ModelSettings, period: Period,
               hvac_command: float = 0.0, ground12: list[float] | None = None) -> pd.DataFrame:
    """Step the model over a period with a constant HVAC command in [-1, 1] (times max power, AC map).

    Returns one row per step start and the end: time, outdoor dry-bulb, GHI, zone temperatures (degC).
    """
    if not -1.0 <= hvac_command <= 1.0:
        raise ValueError(f"hvac_command must lie in [-1, 1] (a fraction of max_power), got {hvac_command}")
    dt = settings.dt
    model = BuildingModel(building, settings, time_zone=weather.time_zone)
    series = bear_inputs(weather, dt, ground12)  # ground12 None: the weather's ground temperatures
    first = int(round(period.start_s / dt))
    steps = int(round(period.length_s / dt))
    if first + steps > len(series["T_out"]):
        raise ValueError(f"the weather covers {len(series['T_out'])} steps of {dt} s; the period needs {first + steps}")
    window = slice(first, first + steps)
    q = hvac_command * model.ac_map * settings.max_power
    x0 = np.full(model.n_states, float(np.mean(settings.per_zone("target", model.n_zones, 22.0))))
    dni, dhi = (resample_hourly(weather.data[c].to_numpy(dtype=float), dt)[window] for c in ("dni", "dhi"))
    x = simulate(model, x0, series["T_out"][window], series["T_ground"][window], series["ghi"][window],
                 q, settings.activity, dt, t0=first * dt, dni=dni, dhi=dhi, step=stepper(model, dt))
    times = YEAR_START + pd.to_timedelta(period.start_s + dt * np.arange(steps + 1), unit="s")
    frame = pd.DataFrame(x[:, : model.n_zones], columns=[f"T[{n}]" for n in model.zone_names])
    # The weather of the last row is that of the step after the period, where the series has it.
    last = min(first + steps, len(series["T_out"]) - 1)
    frame.insert(0, "ghi", np.append(series["ghi"][window], series["ghi"][last]))
    frame.insert(0, "T_out", np.append(series["T_out"][window], series["T_out"][last]))
    frame.insert(0, "time", times)
    return frame


def plot_run(frame: pd.DataFrame, title: str):
    """A matplotlib figure of zone and outdoor temperatures over time (not registered with pyplot)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 5), dpi=100)
    ax = fig.subplots()
    for col in frame.columns:
        if col.startswith("T["):
            ax.plot(frame["time"], frame[col], lw=0.8, label=col[2:-1])
    ax.plot(frame["time"], frame["T_out"], "k--", lw=1.2, label="outdoor")
    ax.set_ylabel("temperature (degC)")
    ax.set_title(title)
    ax.legend(fontsize=6, ncol=3, loc="upper left")
    fig.autofmt_xdate()
    fig.tight_layout()
    return fig
