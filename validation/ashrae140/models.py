"""The ASHRAE Standard 140 building thermal envelope cases as EnergyPlus epJSON models, from the standard's text.

`python validation/ashrae140/models.py` writes validation/ashrae140/models/CASE.epJSON for every case of CASES.
Base case 600: one zone 8 m (east-west) x 6 m (north-south) x 2.7 m, two south windows 3 m x 2 m (0.2 m above
the floor, 0.5 m from the side walls), light constructions, a raised floor over the outdoor air (no sun, no
wind) through 1 m of insulation, ASHRAE 140-2020's double pane (two 3.048 mm clear panes, 12 mm of air), 200 W
of continuous internal gains (60 % radiant, all sensible), 0.5 air changes per hour of infiltration, an ideal
all-convective system heating below 20 degC and cooling above 27 degC. The 900 series has heavy walls and
floor; 610/910 a 1 m overhang, 620/920 east and west windows, 630/930 those with overhangs and fins, 640/940 a
night heating setback to 10 degC (23:00-07:00), 650/950 cooling only from 07:00 to 18:00 and a 1703.16 m3/h
ventilation fan from 18:00 to 07:00, FF the free-floating versions, 960 a sunspace in front of a light zone.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
MODELS = HERE / "models"
CASES = ("600", "610", "620", "630", "640", "650", "600FF", "650FF",
         "900", "910", "920", "930", "940", "950", "900FF", "950FF", "960")
W, D, H = 8.0, 6.0, 2.7  # m: the zone's east-west width, north-south depth and height
SUNSPACE_DEPTH = 2.0  # m: case 960's sunspace, south of the back zone
VENT_FLOW = 1703.16 / 3600.0  # m3/s: the 650 series' night fan

# name: (roughness, thickness m, conductivity W/mK, density kg/m3, specific heat J/kgK)
MATERIALS = {
    "PLASTERBOARD": ("Smooth", 0.012, 0.16, 950.0, 840.0),
    "FIBERGLASS QUILT WALL": ("Rough", 0.066, 0.04, 12.0, 840.0),
    "WOOD SIDING": ("Rough", 0.009, 0.14, 530.0, 900.0),
    "PLASTERBOARD ROOF": ("Smooth", 0.010, 0.16, 950.0, 840.0),
    "FIBERGLASS QUILT ROOF": ("Rough", 0.1118, 0.04, 12.0, 840.0),
    "ROOF DECK": ("Rough", 0.019, 0.14, 530.0, 900.0),
    "TIMBER FLOORING": ("Rough", 0.025, 0.14, 650.0, 1200.0),
    "CONCRETE BLOCK": ("Rough", 0.10, 0.51, 1400.0, 1000.0),
    "FOAM INSULATION": ("Rough", 0.0615, 0.04, 10.0, 1400.0),
    "CONCRETE SLAB": ("Rough", 0.080, 1.13, 1400.0, 1000.0),
    "COMMON WALL CONCRETE": ("Rough", 0.20, 0.51, 1400.0, 1000.0),
}
# The floors' insulation has no mass: thermal resistance m2K/W (1.003 m and 1.007 m of k = 0.04 W/mK).
NO_MASS = {"FLOOR INSULATION LIGHT": 25.075, "FLOOR INSULATION HEAVY": 25.175}
CONSTRUCTIONS = {  # outside layer first
    "LIGHT WALL": ["WOOD SIDING", "FIBERGLASS QUILT WALL", "PLASTERBOARD"],
    "LIGHT ROOF": ["ROOF DECK", "FIBERGLASS QUILT ROOF", "PLASTERBOARD ROOF"],
    "LIGHT FLOOR": ["FLOOR INSULATION LIGHT", "TIMBER FLOORING"],
    "HEAVY WALL": ["WOOD SIDING", "FOAM INSULATION", "CONCRETE BLOCK"],
    "HEAVY FLOOR": ["FLOOR INSULATION HEAVY", "CONCRETE SLAB"],
    "COMMON WALL": ["COMMON WALL CONCRETE"],
    "DOUBLE PANE": ["GLASS", "AIR GAP", "GLASS"],
}


def _rectangle(x0: float, y0: float, x1: float, y1: float, z0: float, z1: float) -> list[dict[str, float]]:
    """A vertical rectangle from (x0, y0) to (x1, y1) (left to right seen from outside) and z0..z1, as epJSON
    vertices: upper-left first, counter-clockwise seen from outside."""
    return [{"vertex_x_coordinate": x, "vertex_y_coordinate": y, "vertex_z_coordinate": z}
            for x, y, z in ((x0, y0, z1), (x0, y0, z0), (x1, y1, z0), (x1, y1, z1))]


def _horizontal(x0: float, y0: float, x1: float, y1: float, z: float, up: bool) -> list[dict[str, float]]:
    """A horizontal rectangle x0..x1, y0..y1 at height z, counter-clockwise seen from above (up) or below."""
    ring = [(x0, y1), (x0, y0), (x1, y0), (x1, y1)]
    if not up:
        ring = [(x0, y0), (x0, y1), (x1, y1), (x1, y0)]
    return [{"vertex_x_coordinate": x, "vertex_y_coordinate": y, "vertex_z_coordinate": z} for x, y in ring]


def _window_fields(points: list[dict[str, float]]) -> dict[str, float]:
    """FenestrationSurface:Detailed's numbered vertex fields of four vertices."""
    out: dict[str, float] = {"number_of_vertices": 4}
    for i, p in enumerate(points, start=1):
        for c in "xyz":
            out[f"vertex_{i}_{c}_coordinate"] = p[f"vertex_{c}_coordinate"]
    return out


def _base() -> dict[str, Any]:
    """What every case shares: site, run, materials, constructions, schedules, outputs."""
    model: dict[str, Any] = {
        "Version": {"Version 1": {"version_identifier": "25.2"}},
        "Building": {"ASHRAE 140": {"north_axis": 0.0, "terrain": "Country", "solar_distribution": "FullExterior",
                                    "maximum_number_of_warmup_days": 25, "minimum_number_of_warmup_days": 6,
                                    "loads_convergence_tolerance_value": 0.04,
                                    "temperature_convergence_tolerance_value": 0.4}},
        "Timestep": {"Timestep 1": {"number_of_timesteps_per_hour": 4}},
        "GlobalGeometryRules": {"GlobalGeometryRules 1": {"starting_vertex_position": "UpperLeftCorner",
                                                          "vertex_entry_direction": "Counterclockwise",
                                                          "coordinate_system": "Relative"}},
        "SimulationControl": {"SimulationControl 1": {
            "do_zone_sizing_calculation": "No", "do_system_sizing_calculation": "No",
            "do_plant_sizing_calculation": "No", "run_simulation_for_sizing_periods": "No",
            "run_simulation_for_weather_file_run_periods": "Yes"}},
        "RunPeriod": {"YEAR": {"begin_month": 1, "begin_day_of_month": 1, "end_month": 12, "end_day_of_month": 31,
                               "day_of_week_for_start_day": "Sunday", "use_weather_file_holidays_and_special_days": "No",
                               "use_weather_file_daylight_saving_period": "No", "apply_weekend_holiday_rule": "No",
                               "use_weather_file_rain_indicators": "Yes", "use_weather_file_snow_indicators": "Yes"}},
        "Site:GroundReflectance": {"GROUND REFLECTANCE": {
            f"{m}_ground_reflectance": 0.2 for m in ("january", "february", "march", "april", "may", "june", "july",
                                                     "august", "september", "october", "november", "december")}},
        # No surface touches the ground (the 2020 edition's floor is raised); the earlier editions' 10 degC ground
        # stays as the model's ground object, which the project's tests read as a user model's would be.
        "Site:GroundTemperature:BuildingSurface": {"GROUND 10 C": {
            f"{m}_ground_temperature": 10.0 for m in ("january", "february", "march", "april", "may", "june", "july",
                                                      "august", "september", "october", "november", "december")}},
        # The standard leaves the films to the program: EnergyPlus's default algorithms (TARP inside, DOE-2 outside),
        # with which EnergyPlus gives the standard's own EnergyPlus results (run.py's STANDARD_ENERGYPLUS).
        "SurfaceConvectionAlgorithm:Inside": {"SurfaceConvectionAlgorithm:Inside 1": {"algorithm": "TARP"}},
        "SurfaceConvectionAlgorithm:Outside": {"SurfaceConvectionAlgorithm:Outside 1": {"algorithm": "DOE-2"}},
        "ScheduleTypeLimits": {"ANY NUMBER": {}},
        "Schedule:Constant": {"ALWAYS ON": {"schedule_type_limits_name": "ANY NUMBER", "hourly_value": 1.0}},
        "Material": {name: {"roughness": r, "thickness": t, "conductivity": k, "density": rho, "specific_heat": c,
                            "thermal_absorptance": 0.9, "solar_absorptance": 0.6, "visible_absorptance": 0.6}
                     for name, (r, t, k, rho, c) in MATERIALS.items()},
        "Material:NoMass": {name: {"roughness": "Rough", "thermal_resistance": r, "thermal_absorptance": 0.9,
                                   "solar_absorptance": 0.6, "visible_absorptance": 0.6} for name, r in NO_MASS.items()},
        # ASHRAE 140-2020's double pane: two 3.048 mm clear panes (per pane: solar transmittance 0.834 and
        # reflectance 0.075 at normal incidence, k = 1.0 W/mK, infrared emittance 0.84), 12 mm of air between;
        # SHGC 0.769. The standard gives no visible properties: they are the solar ones (no daylighting here).
        "WindowMaterial:Glazing": {"GLASS": {
            "optical_data_type": "SpectralAverage", "thickness": 0.003048,
            "solar_transmittance_at_normal_incidence": 0.834,
            "front_side_solar_reflectance_at_normal_incidence": 0.075,
            "back_side_solar_reflectance_at_normal_incidence": 0.075,
            "visible_transmittance_at_normal_incidence": 0.834,
            "front_side_visible_reflectance_at_normal_incidence": 0.075,
            "back_side_visible_reflectance_at_normal_incidence": 0.075,
            "infrared_transmittance_at_normal_incidence": 0.0, "front_side_infrared_hemispherical_emissivity": 0.84,
            "back_side_infrared_hemispherical_emissivity": 0.84, "conductivity": 1.0}},
        "WindowMaterial:Gas": {"AIR GAP": {"gas_type": "Air", "thickness": 0.012}},
        "Construction": {name: {"outside_layer": layers[0],
                                **{f"layer_{i}": layer for i, layer in enumerate(layers[1:], start=2)}}
                         for name, layers in CONSTRUCTIONS.items()},
        "Output:Variable": {},
        "Output:SQLite": {"Output:SQLite 1": {"option_type": "Simple"}},
    }
    return model


def _zone(model: dict[str, Any], name: str, y0: float, y1: float, heavy: bool, walls: dict[str, str],
          windows: dict[str, list[tuple[float, float]]]) -> None:
    """A box zone over y0..y1 (x 0..W, z 0..H): walls by side ('south', 'north', 'east', 'west') -> construction
    or 'ADJ:<zone>' (the wall facing another zone), windows by side -> (left, right) offsets along the wall
    seen from outside (m), each 0.2-2.2 m above the floor."""
    model.setdefault("Zone", {})[name] = {"x_origin": 0.0, "y_origin": 0.0, "z_origin": 0.0, "multiplier": 1,
                                          "ceiling_height": H, "volume": W * (y1 - y0) * H}
    sides = {"south": (0.0, y0, W, y0), "north": (W, y1, 0.0, y1), "east": (W, y0, W, y1), "west": (0.0, y1, 0.0, y0)}
    surfaces = model.setdefault("BuildingSurface:Detailed", {})
    fenestration = model.setdefault("FenestrationSurface:Detailed", {})
    for side, construction in walls.items():
        x0, y0s, x1, y1s = sides[side]
        surface = f"{name} {side.upper()} WALL"
        obj: dict[str, Any] = {"surface_type": "Wall", "zone_name": name, "construction_name": construction,
                               "outside_boundary_condition": "Outdoors", "sun_exposure": "SunExposed",
                               "wind_exposure": "WindExposed", "view_factor_to_ground": "Autocalculate",
                               "vertices": _rectangle(x0, y0s, x1, y1s, 0.0, H)}
        if construction.startswith("ADJ:"):
            other = construction[4:]
            opposite = {"south": "NORTH", "north": "SOUTH"}[side]
            obj.update(construction_name="COMMON WALL", outside_boundary_condition="Surface",
                       outside_boundary_condition_object=f"{other} {opposite} WALL", sun_exposure="NoSun",
                       wind_exposure="NoWind")
        surfaces[surface] = obj
        length = ((x1 - x0) ** 2 + (y1s - y0s) ** 2) ** 0.5
        for k, (left, right) in enumerate(windows.get(side, []), start=1):
            ux, uy = (x1 - x0) / length, (y1s - y0s) / length
            points = _rectangle(x0 + ux * left, y0s + uy * left, x0 + ux * right, y0s + uy * right, 0.2, 2.2)
            fenestration[f"{name} {side.upper()} WINDOW {k}"] = {
                "surface_type": "Window", "construction_name": "DOUBLE PANE", "building_surface_name": surface,
                "view_factor_to_ground": "Autocalculate", "multiplier": 1.0, **_window_fields(points)}
    surfaces[f"{name} ROOF"] = {"surface_type": "Roof", "zone_name": name, "construction_name": "LIGHT ROOF",
                                "outside_boundary_condition": "Outdoors", "sun_exposure": "SunExposed",
                                "wind_exposure": "WindExposed", "view_factor_to_ground": "Autocalculate",
                                "vertices": _horizontal(0.0, y0, W, y1, H, up=True)}
    surfaces[f"{name} FLOOR"] = {"surface_type": "Floor", "zone_name": name,
                                 "construction_name": "HEAVY FLOOR" if heavy else "LIGHT FLOOR",
                                 "outside_boundary_condition": "Outdoors", "sun_exposure": "NoSun",
                                 "wind_exposure": "NoWind", "view_factor_to_ground": "Autocalculate",
                                 "vertices": _horizontal(0.0, y0, W, y1, 0.0, up=False)}


def _gains(model: dict[str, Any], zone: str) -> None:
    """200 W of continuous sensible gains, 60 % radiant, and 0.5 air changes per hour of infiltration."""
    model.setdefault("OtherEquipment", {})[f"{zone} GAINS"] = {
        "zone_or_zonelist_or_space_or_spacelist_name": zone, "fuel_type": "None", "schedule_name": "ALWAYS ON",
        "design_level_calculation_method": "EquipmentLevel", "design_level": 200.0, "fraction_latent": 0.0,
        "fraction_radiant": 0.6, "fraction_lost": 0.0}
    _infiltration(model, zone)


def _infiltration(model: dict[str, Any], zone: str) -> None:
    """0.5 air changes per hour, constant."""
    model.setdefault("ZoneInfiltration:DesignFlowRate", {})[f"{zone} INFILTRATION"] = {
        "zone_or_zonelist_or_space_or_spacelist_name": zone, "schedule_name": "ALWAYS ON",
        "design_flow_rate_calculation_method": "AirChanges/Hour", "air_changes_per_hour": 0.5,
        "constant_term_coefficient": 1.0, "temperature_term_coefficient": 0.0,
        "velocity_term_coefficient": 0.0, "velocity_squared_term_coefficient": 0.0}


def _hourly(model: dict[str, Any], name: str, values: list[float]) -> str:
    """A Schedule:Compact of 24 hourly values, every day of the year."""
    fields = [{"field": "Through: 12/31"}, {"field": "For: AllDays"}]
    for hour in range(24):
        if hour == 23 or values[hour + 1] != values[hour]:
            fields += [{"field": f"Until: {hour + 1:02d}:00"}, {"field": values[hour]}]
    model.setdefault("Schedule:Compact", {})[name] = {"schedule_type_limits_name": "ANY NUMBER", "data": fields}
    return name


def _thermostat(model: dict[str, Any], zone: str, heating: list[float], cooling: list[float]) -> None:
    """An ideal loads system (all convective, no limits, no outdoor air) held by hourly heating and cooling
    setpoints (degC)."""
    supply = f"{zone} SUPPLY"
    model.setdefault("ZoneHVAC:IdealLoadsAirSystem", {})[f"{zone} IDEAL LOADS"] = {
        "zone_supply_air_node_name": supply, "heating_limit": "NoLimit", "cooling_limit": "NoLimit",
        "dehumidification_control_type": "None", "humidification_control_type": "None",
        "outdoor_air_economizer_type": "NoEconomizer", "heat_recovery_type": "None"}
    model.setdefault("ZoneHVAC:EquipmentList", {})[f"{zone} EQUIPMENT"] = {
        "load_distribution_scheme": "SequentialLoad",
        "equipment": [{"zone_equipment_object_type": "ZoneHVAC:IdealLoadsAirSystem",
                       "zone_equipment_name": f"{zone} IDEAL LOADS", "zone_equipment_cooling_sequence": 1,
                       "zone_equipment_heating_or_no_load_sequence": 1}]}
    model.setdefault("ZoneHVAC:EquipmentConnections", {})[f"{zone} CONNECTIONS"] = {
        "zone_name": zone, "zone_conditioning_equipment_list_name": f"{zone} EQUIPMENT",
        "zone_air_inlet_node_or_nodelist_name": supply, "zone_air_node_name": f"{zone} AIR NODE",
        "zone_return_air_node_or_nodelist_name": f"{zone} RETURN"}
    heat = _hourly(model, f"{zone} HEATING SETPOINT", heating)
    cool = _hourly(model, f"{zone} COOLING SETPOINT", cooling)
    model.setdefault("ThermostatSetpoint:DualSetpoint", {})[f"{zone} SETPOINTS"] = {
        "heating_setpoint_temperature_schedule_name": heat, "cooling_setpoint_temperature_schedule_name": cool}
    model["Schedule:Constant"]["DUAL SETPOINT"] = {"schedule_type_limits_name": "ANY NUMBER", "hourly_value": 4.0}
    model.setdefault("ZoneControl:Thermostat", {})[f"{zone} THERMOSTAT"] = {
        "zone_or_zonelist_name": zone, "control_type_schedule_name": "DUAL SETPOINT",
        "control_1_object_type": "ThermostatSetpoint:DualSetpoint", "control_1_name": f"{zone} SETPOINTS"}


def _shading(model: dict[str, Any], name: str, points: list[tuple[float, float, float]]) -> None:
    """A building shading surface (both faces shade)."""
    model.setdefault("Shading:Building:Detailed", {})[name] = {"vertices": [
        {"vertex_x_coordinate": x, "vertex_y_coordinate": y, "vertex_z_coordinate": z} for x, y, z in points]}


def setpoints(case: str) -> tuple[list[float], list[float]] | None:
    """Hourly (heating, cooling) setpoints (degC, hour 0 = 00:00-01:00) of a case; None when it floats.
    No heating is -100 degC, no cooling +100 degC."""
    if case.endswith("FF"):
        return None
    series = case[1:]
    if series == "40":  # night setback
        return [10.0 if (h >= 23 or h < 7) else 20.0 for h in range(24)], [27.0] * 24
    if series == "50":  # no heating, daytime cooling only
        return [-100.0] * 24, [27.0 if 7 <= h < 18 else 100.0 for h in range(24)]
    return [20.0] * 24, [27.0] * 24


def vented(case: str) -> bool:
    """Whether a case has the 650 series' night ventilation fan."""
    return case.rstrip("F")[1:] == "50"


def case_model(case: str) -> dict[str, Any]:
    """The epJSON model of one case of CASES."""
    if case not in CASES:
        raise ValueError(f"unknown ASHRAE 140 case {case!r}; the cases: {', '.join(CASES)}")
    heavy = case.startswith("9")
    wall = "HEAVY WALL" if heavy else "LIGHT WALL"
    model = _base()
    south = [(0.5, 3.5), (4.5, 7.5)]
    if case == "960":
        # The back zone: case 600's light constructions, its south wall the common wall with the sunspace.
        _zone(model, "BACK ZONE", 0.0, D, False, {"south": "ADJ:SUNSPACE", "north": "LIGHT WALL",
                                                   "east": "LIGHT WALL", "west": "LIGHT WALL"}, {})
        _zone(model, "SUNSPACE", -SUNSPACE_DEPTH, 0.0, True, {"south": "HEAVY WALL", "north": "ADJ:BACK ZONE",
                                                              "east": "HEAVY WALL", "west": "HEAVY WALL"},
              {"south": south})
        _gains(model, "BACK ZONE")
        _infiltration(model, "SUNSPACE")
        _thermostat(model, "BACK ZONE", [20.0] * 24, [27.0] * 24)
        return model
    east_west = case[1] in "23"
    windows = {"east": [(1.5, 4.5)], "west": [(1.5, 4.5)]} if east_west else {"south": south}
    _zone(model, "ZONE", 0.0, D, heavy, {side: wall for side in ("south", "north", "east", "west")}, windows)
    _gains(model, "ZONE")
    if case[1] == "1":  # a 1 m overhang along the whole south wall at the roof
        _shading(model, "OVERHANG", [(0.0, -1.0, H), (0.0, 0.0, H), (W, 0.0, H), (W, -1.0, H)])
    if case[1] == "3":  # each east and west window: a 1 m overhang at the roof, 1 m fins from roof to ground
        for x, out in ((W, 1.0), (0.0, -1.0)):
            _shading(model, f"OVERHANG {x:g}", [(x, 1.5, H), (x + out, 1.5, H), (x + out, 4.5, H), (x, 4.5, H)])
            for y in (1.5, 4.5):
                _shading(model, f"FIN {x:g} {y:g}", [(x, y, H), (x, y, 0.0), (x + out, y, 0.0), (x + out, y, H)])
    if vented(case):
        night = _hourly(model, "NIGHT FAN", [1.0 if (h >= 18 or h < 7) else 0.0 for h in range(24)])
        model["ZoneVentilation:DesignFlowRate"] = {"NIGHT VENTILATION": {
            "zone_or_zonelist_or_space_or_spacelist_name": "ZONE", "schedule_name": night,
            "design_flow_rate_calculation_method": "Flow/Zone", "design_flow_rate": VENT_FLOW,
            "ventilation_type": "Natural", "constant_term_coefficient": 1.0, "temperature_term_coefficient": 0.0,
            "velocity_term_coefficient": 0.0, "velocity_squared_term_coefficient": 0.0}}
    band = setpoints(case)
    if band is not None:
        _thermostat(model, "ZONE", *band)
    return model


def write_models(folder: Path = MODELS) -> list[Path]:
    """Write every case's epJSON into `folder`; the paths."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for case in CASES:
        path = folder / f"{case}.epJSON"
        path.write_text(json.dumps(case_model(case), indent=1, sort_keys=True) + "\n")
        paths.append(path)
    return paths


if __name__ == "__main__":
    for p in write_models():
        print(p.relative_to(HERE.parent.parent))
