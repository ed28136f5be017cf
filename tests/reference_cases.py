"""Turning BEAR's golden records into this project's building specs and settings."""

from __future__ import annotations

from bear_fmu.model import BuildingSpec, ModelSettings, Zone
from bear_fmu.model.settings import settings_from_bear_kwargs

# BEAR's hard-coded U lists (reference README), for the buildings of the golden records.
BEAR_U = {
    "OfficeMedium": (6.299, 3.839, 0.514, 0.228, 4.488, 0.319, 2.615),
    "OfficeSmall": (6.299, 3.839, 0.514, 0.228, 4.488, 0.319, 2.615),
    "RetailStripmall": (6.299, 0.1125, 0.514, 0.228, 0.228, 0.1125, 3.695),
    "Warehouse": (0.774, 0.1926, 1.044, 0.5892, 10.06, 0.1926, 2.557),
    "RestaurantSitDown": (6.299, 0.158, 0.514, 4.706, 0.158, 0.194, 2.557),
    "RetailStandalone": (6.299, 0.047, 0.984, 0.228, 0.228, 0.047, 3.695),
}
TUCSON_TZ = -7.0
GOLDEN_CASES = (  # the records of ../shared/bear-reference's trajectories file
    "OfficeMedium_HotDry_Tucson_default", "OfficeSmall_HotDry_Tucson_default",
    "RetailStripmall_HotDry_Tucson_default", "Warehouse_HotDry_Tucson_default",
    "RestaurantSitDown_HotDry_Tucson_default", "RetailStandalone_HotDry_Tucson_default",
    "OfficeMedium_HotDry_Tucson_occupied_900s",
)
TUCSON_GHI_MAX = 1064.0  # W/m2, the year's maximum in BEAR's Tucson file


def reference_spec(record: dict) -> BuildingSpec:
    """The building of a golden record, from its zone table."""
    cols = record["zone_columns"]
    zones = []
    for row in record["zones_sorted"]:
        rec = dict(zip(cols, row))
        zones.append(Zone(name=rec["name"], **{k: float(rec[k]) for k in cols if k not in ("name", "index")}))
    return BuildingSpec(record["building"], tuple(zones), BEAR_U[record["building"]])


def reference_settings(record: dict) -> ModelSettings:
    """The classic settings of a golden record."""
    return settings_from_bear_kwargs(record["kwargs"])
