"""Model settings: every entry of the BEAR paper's variable table, with BEAR's defaults."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

# "paper": the paper's physics on EnergyPlus zone boxes; "classic": BEAR's code exactly; "envelope": zones with
# layered envelope mass, infiltration, scheduled gains and solar geometry (envelope.py). "auto", the default,
# is envelope where the building's data carry it and paper where not (a table report, zone multipliers).
PHYSICS = ("paper", "classic", "envelope")
AUTO = "auto"
DEFAULT_PHYSICS = AUTO
U_NAMES = ("intwall", "floor", "outwall", "roof", "ceiling", "groundfloor", "window")

# BEAR's SHGC weight (classic); the paper's physics uses the SHGC itself (weight 1).
CLASSIC_SHGC_WEIGHT = 0.01


@dataclass(frozen=True)
class ModelSettings:
    """Settings of one BEAR model (SI units; temperatures in degC).

    physics: "envelope" (envelope mass, infiltration, gains schedules and solar from the spec's extra data;
    u_values, shgc, shgc_weight and ground_weight do not apply), "paper" (the paper's physics on zone boxes),
    "classic" (BEAR's code exactly, quirks included) or "auto" (the default: envelope where the building
    carries its data, else paper; made concrete by `resolved` when a model is built).
    u_values: [intwall, floor, outwall, roof, ceiling, groundfloor, window] in W/m2K; None takes the building's.
    target: comfort target per zone (degC), a scalar for all zones.
    dt: time resolution in s. reward_gamma: (energy weight, comfort weight) of BEAR's reward.
    shgc: window solar heat gain coefficient; shgc_weight: its weight (None: 0.01 classic, else 1.0).
    ground_weight: fraction of the ground-floor conductance kept. full_occ: people per zone (None: 0).
    activity: metabolic rate in W/person (a schedule can be passed at each step). ac_map: 1 where a zone
    has HVAC (None: all). max_power: HVAC power per zone in W.
    """

    physics: str = DEFAULT_PHYSICS
    u_values: tuple[float, ...] | None = None
    target: float | tuple[float, ...] = 22.0
    dt: float = 3600.0
    reward_gamma: tuple[float, float] = (0.001, 0.999)
    shgc: float = 0.252
    shgc_weight: float | None = None
    ground_weight: float = 0.5
    full_occ: tuple[float, ...] | None = None
    activity: float = 120.0
    ac_map: tuple[float, ...] | None = None
    max_power: float = 8000.0

    def __post_init__(self) -> None:
        if self.physics not in PHYSICS + (AUTO,):
            raise ValueError(f"physics must be one of {PHYSICS + (AUTO,)}, got {self.physics!r}")
        if self.u_values is not None and len(self.u_values) != len(U_NAMES):
            raise ValueError(f"u_values needs 7 values {list(U_NAMES)}, got {len(self.u_values)}")
        for name in ("dt", "max_power"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        for name in ("shgc", "ground_weight", "activity"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative finite number, got {value!r}")
        if len(self.reward_gamma) != 2:
            raise ValueError(f"reward_gamma needs 2 weights (energy, comfort), got {self.reward_gamma!r}")

    def resolved(self, envelope_data: bool) -> "ModelSettings":
        """These settings with "auto" made concrete: envelope if the building carries its data, else paper."""
        if self.physics != AUTO:
            return self
        return replace(self, physics="envelope" if envelope_data else "paper")

    @property
    def effective_shgc_weight(self) -> float:
        """The SHGC weight in force: the given one, else 0.01 (classic) or 1.0 (the paper's Q_s = SHGC A GHI)."""
        if self.shgc_weight is not None:
            return float(self.shgc_weight)
        return CLASSIC_SHGC_WEIGHT if self.physics == "classic" else 1.0

    def per_zone(self, name: str, n_zones: int, fill: float) -> np.ndarray:
        """A per-zone setting as an array of n_zones values (scalars broadcast, None -> fill)."""
        value = getattr(self, name)
        if value is None:
            return np.full(n_zones, float(fill))
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            return np.full(n_zones, float(arr))
        if arr.shape != (n_zones,):
            raise ValueError(f"{name} needs one value per zone ({n_zones}), got {arr.shape[0]}")
        return arr.copy()

    def with_(self, **changes: Any) -> "ModelSettings":
        """A copy with some settings changed (lists become tuples)."""
        return replace(self, **{k: _freeze(v) for k, v in changes.items()})

    def to_dict(self) -> dict[str, Any]:
        """A JSON-compatible dict."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "ModelSettings":
        """Settings from a dict, naming unknown keys."""
        valid = set(cls.__dataclass_fields__)
        unknown = set(data) - valid
        if unknown:
            raise ValueError(f"unknown settings {sorted(unknown)}; valid: {sorted(valid)}")
        return cls(**{k: _freeze(v) for k, v in data.items()})


def _freeze(value: Any) -> Any:
    """Lists and arrays as tuples of floats, so settings stay hashable."""
    if isinstance(value, (list, tuple, np.ndarray)):
        return tuple(float(v) for v in value)
    return value


def settings_from_bear_kwargs(kwargs: dict[str, Any], physics: str = "classic") -> ModelSettings:
    """Settings from BEAR's keyword names (time_reso, full_occ, ACmap, ...)."""
    rename = {"time_reso": "dt", "ACmap": "ac_map", "AC_map": "ac_map", "U_Wall": "u_values",
              "Occupower": "activity"}
    mapped: dict[str, Any] = {"physics": physics}
    for key, value in kwargs.items():
        mapped[rename.get(key, key)] = value
    return ModelSettings.from_dict(mapped)

