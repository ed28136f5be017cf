"""Envelope data and hourly gains schedules of a building, from one EnergyPlus run, for the "envelope" physics.

One EnergyPlus year of the model in the weather (`bear_fmu.energyplus.envelope_run`: free-floating, its HVAC
removed by `bear_fmu.energyplus.protocols`, or under ideal loads where EnergyPlus cannot float it) gives:
- from eplusout.eio (Output:Surfaces:List Details, Output:Constructions): every heat-transfer surface with
  its zone, class, net area, azimuth, tilt, construction, boundary condition (outdoors, ground, another
  surface, itself = adiabatic or internal mass), sun exposure and sky view factor; every construction's
  layers (thickness, conductivity, density, specific heat, resistance) and face absorptances, including
  the F-factor constructions EnergyPlus generates; every window construction's SHGC and normal-incidence
  solar transmittance, and its glass layers' normal-incidence solar transmittance and reflectances (a simple
  glazing system's: the one equivalent layer EnergyPlus derives from it, with the system's U-factor and SHGC from
  the model); the ground reflectance, the people's radiant fraction and the wind profiles of the
  weather station and the site (for the exterior films, at the run's mean wind speed; still air on a face
  the model declares NoWind);
- from the zone-timestep outputs (eplusout.csv), averaged per hour: per zone the convective, long-wave
  radiant and visible heat of lights and equipment (zone totals minus the people's), occupant count and
  activity, infiltration mass flow; for the site, the long-wave sky deficit sigma (T_out^4 - T_sky^4);
  each sun-exposed face's sunlit fraction, which for the faces the building itself or its shading surfaces
  shade scales their beam and circumsolar light in the solar geometry, with, from the eio's vertices, the shares
  of their isotropic sky and horizon the building's other faces and the shading surfaces leave them
  (`shade_faces`, `bear_fmu.model.shading`; their sky diffuse, and their long-wave view of the sky);
- from the model (epJSON), its ZoneVentilation:DesignFlowRate objects: design flow, coefficients and
  temperature limits, with the run's hourly schedule values, wind at the zone's height and outdoor air density.
Spec-level results are cached like the building specs (per EnergyPlus version, model and weather file), the
run's reports apart from them (an edit to this code re-derives the data without running EnergyPlus).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import sys
import tempfile
import warnings
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Union

import numpy as np

from bear_fmu.cache import cache_key, get_or_build_json, sha256_file, source_digest
from bear_fmu.energyplus.buildings import _resolve, is_table_report, load_building
from bear_fmu.energyplus.envelope_run import (SCHEDULE_VALUE, SUNLIT, EnvelopeExtractionError,
                                             load_reports, run_year)
from bear_fmu.energyplus.runner import EnergyPlusError, energyplus_version, load_model
from bear_fmu.model.building import BuildingSpec
from bear_fmu.model.envelope import (
    ENVELOPE_KEY,
    SCHEDULES_KEY,
    SOLAR_KEY,
    Element,
    EnvelopeData,
    Window,
    opaque_groups,
    outside_film,
    window_groups,
)
from bear_fmu.model.airflow import (air_density, design_flow_conductance, mass_flow_conductance, opening_conductances,
                                    opening_effectiveness)
from bear_fmu.model.exterior import (ROUGHNESS, doe2_film, forced_at_height, polygon, sky_deficit, station_factor,
                                     tarp_forced, wind_profile)
from bear_fmu.model.gains import NO_LIMIT, Schedules, Ventilation
from bear_fmu.model.glazing import Simple
from bear_fmu.model.settings import AUTO, ModelSettings
from bear_fmu.model.shading import SkyShading, sky_shading

CACHE_NAMESPACE = "envelope"
SITE_KEY = "site"
SUNLIT_KEY = "sunlit"  # extract's hourly sunlit fractions of the shading groups, for the solar geometry
SKY_SHADING_KEY = "sky_shading"  # extract's isotropic and horizon sky shading ratios of the shading groups
RUN_KEY = "run"  # the EnergyPlus run the data came from: its protocol, and why it was not free-floating

Source = Union[str, "os.PathLike[str]"]

_VENTILATION = "ZoneVentilation:DesignFlowRate"
_OPENING = "ZoneVentilation:WindandStackOpenArea"
# ZoneVentilation temperature limits (epJSON field -> Ventilation field); EnergyPlus's defaults are +-100 C.
_VENTILATION_LIMITS = {"minimum_indoor_temperature": "min_indoor", "maximum_indoor_temperature": "max_indoor",
                       "minimum_outdoor_temperature": "min_outdoor", "maximum_outdoor_temperature": "max_outdoor",
                       "delta_temperature": "delta"}
_GROUND_BOUNDARIES = ("ground", "fcground", "groundfcfactormethod", "groundslabpreprocessoraverage",
                      "groundbasementpreprocessoraverage")
_WINDOW_CLASSES = ("window", "glassdoor", "tubulardaylightdome", "tubulardaylightdiffuser")
SINGLE_PANE_U = 4.5  # W/m2K: a simple-glazing U-value at or above this behaves like one pane
DEFAULT_GROUND_REFLECTANCE = 0.2  # EnergyPlus's, when the eio reports none
_MONTH_COLUMNS = ("Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec")


def _fields(line: str) -> list[str]:
    """The comma-separated fields of an eio line, stripped."""
    return [f.strip() for f in line.split(",")]


def _header(lines: list[str], tag: str) -> list[str]:
    """Column names of an eio record type from its '! <tag>,...' header line."""
    for line in lines:
        if line.startswith(f"! <{tag}>"):
            return _fields(line)[1:]
    raise EnvelopeExtractionError(f"eplusout.eio has no '{tag}' records (Output:Surfaces:List / "
                                  "Output:Constructions missing from the run?)")


def _records(lines: list[str], tag: str, optional: bool = False) -> list[dict[str, str]]:
    """The records of one eio type as dicts keyed by their header's column names; optional: none (rather than an
    error) where the eio has no such type (EnergyPlus writes a gain's header only when the model has one)."""
    if optional and not any(line.startswith(f"! <{tag}>") for line in lines):
        return []
    names = _header(lines, tag)
    out = []
    for line in lines:
        if line.startswith(tag + ",") or line.startswith(" " + tag + ","):
            values = _fields(line)[1:]
            out.append(dict(zip(names[: len(values)], values)))
    return out


def _col(record: dict[str, str], start: str) -> str:
    """The value of the first column whose name starts with `start` (eio names carry units)."""
    for key, value in record.items():
        if key.startswith(start):
            return value
    raise EnvelopeExtractionError(f"eio record lacks a column {start!r}; it has {list(record)}")


def _named(lines: list[str], tag: str) -> dict[str, int]:
    """Column name (units dropped) -> field index of an eio record type, from its '! <tag>,...' header line."""
    return {name.split("{")[0].strip(): k for k, name in enumerate(_header(lines, tag), start=1)}


def parse_constructions(lines: list[str]) -> dict[str, dict[str, Any]]:
    """Construction name -> layers [(R m2K/W, C J/m2K)] outside to inside and face absorptances, read by the
    column names of the eio's 'Construction CTF', 'Material CTF Summary' and 'Material:Air CTF Summary' headers."""
    construction = _named(lines, "Construction CTF")
    material = _named(lines, "Material CTF Summary")
    air = _named(lines, "Material:Air CTF Summary")
    out: dict[str, dict[str, Any]] = {}
    current: dict[str, Any] | None = None
    remaining = 0
    for line in lines:
        f = _fields(line)
        if f[0] == "Construction CTF":
            current = {"layers": [], "absorptance": {
                key: float(f[construction[column]]) for key, column in (
                    ("thermal_out", "OuterThermalAbsorptance"), ("thermal_in", "InnerThermalAbsorptance"),
                    ("solar_out", "OuterSolarAbsorptance"), ("solar_in", "InnerSolarAbsorptance"))}}
            out[f[construction["Construction Name"]].upper()] = current
            remaining = int(f[construction["#Layers"]])
        elif current is not None and remaining > 0 and f[0] == "Material CTF Summary":
            thickness, density, heat, resistance = (float(f[material[c]]) for c in (
                "Thickness", "Density", "Specific Heat", "ThermalResistance"))
            current["layers"].append((resistance, density * heat * thickness))
            remaining -= 1
        elif current is not None and remaining > 0 and f[0] == "Material:Air CTF Summary":
            current["layers"].append((float(f[air["ThermalResistance"]]), 0.0))
            remaining -= 1
    return out


def _window_constructions(lines: list[str], glazing: dict[str, Simple | None] | None = None
                          ) -> dict[str, dict[str, Any]]:
    """Window construction name -> layers count, SHGC, solar transmittance at normal incidence, "glass": its
    glass layers' (solar transmittance, front, back reflectance) at normal incidence, outside first, read from
    the 'WindowMaterial:Glazing' records EnergyPlus lists after the construction's, and "simple": the (U, SHGC) of
    a simple glazing system (its one equivalent layer), else (); glass empty unless every layer is named in
    `glazing` (`glazing_materials`: layers of other optical data are not modelled)."""
    glazing = glazing or {}
    tag, glass_tag = "WindowConstruction", "WindowMaterial:Glazing"
    names = _header(lines, tag)
    glass_names = _header(lines, glass_tag) if any(line.startswith(f"! <{glass_tag}>") for line in lines) else []
    out: dict[str, dict[str, Any]] = {}
    current: dict[str, Any] | None = None
    for line in lines:
        f = _fields(line)
        if f[0] == tag:
            r = dict(zip(names, f[1:]))
            current = {"layers": int(_col(r, "#Layers")), "shgc": float(_col(r, "SHGC")),
                       "transmittance": float(_col(r, "Solar Transmittance at Normal Incidence")), "glass": [],
                       "own": True, "simple": ()}
            out[_col(r, "Construction Name").upper()] = current
        elif f[0] == glass_tag and current is not None:
            r = dict(zip(glass_names, f[1:]))
            material = _col(r, "Material Name").upper()
            current["own"] = current["own"] and material in glazing
            current["simple"] = glazing.get(material) or current["simple"]
            current["glass"].append(tuple(float(_col(r, c)) for c in (
                "Solar Transmittance", "Front Solar Reflectance", "Back Solar Reflectance")))
        elif not f[0].startswith("WindowMaterial:"):
            current = None
    for w in out.values():
        own = w.pop("own") and (not w["simple"] or len(w["glass"]) == 1)
        w["glass"], w["simple"] = (tuple(w["glass"]), w["simple"]) if own else ((), ())
    return out


def glazing_materials(model: dict[str, Any]) -> dict[str, Simple | None]:
    """The glass layers whose angular optics the windows take (`bear_fmu.model.glazing`), by name (upper case):
    the model's WindowMaterial:Glazing of spectral-average normal values (None: their optics follow from those)
    and its WindowMaterial:SimpleGlazingSystem (their U-factor W/m2K and SHGC: the simple window model's)."""
    out: dict[str, Simple | None] = {
        name.upper(): None for name, obj in model.get("WindowMaterial:Glazing", {}).items()
        if str(obj.get("optical_data_type", "SpectralAverage")).casefold() == "spectralaverage"}
    for name, obj in model.get("WindowMaterial:SimpleGlazingSystem", {}).items():
        out[name.upper()] = (float(obj["u_factor"]), float(obj["solar_heat_gain_coefficient"]))
    return out


def _surfaces(lines: list[str]) -> list[dict[str, str]]:
    """Heat-transfer surface records, each with the zone of the 'Zone Surfaces' block it is listed under."""
    names = _header(lines, "HeatTransfer Surface")
    zone_names = _header(lines, "Zone Surfaces")
    zone = None
    out = []
    for line in lines:
        f = _fields(line)
        if f[0] == "Zone Surfaces":
            zone = dict(zip(zone_names, f[1:]))["Zone Name"]
        elif f[0] == "Shading Surfaces":
            zone = None
        elif f[0] == "HeatTransfer Surface":
            if zone is None:
                raise EnvelopeExtractionError(f"surface {f[1]} is listed outside a 'Zone Surfaces' block")
            rec = dict(zip(names, f[1:]))
            rec["zone"] = zone
            out.append(rec)
    return out


def _polygon(fields: list[str], names: list[str], what: str) -> np.ndarray:
    """A record's vertices (k, 3) in m, world coordinates: the k = '#Sides' fields of x, y, z after that column
    (Output:Surfaces:List DetailsWithVertices; the header names the first four vertices and then '{etc}')."""
    at = names.index("#Sides") + 1  # fields[0] is the record's tag, names start with its first value
    try:
        sides = int(fields[at])
        corners = np.array([float(v) for v in fields[at + 1:at + 1 + 3 * sides]]).reshape(sides, 3)
    except (ValueError, IndexError):
        raise EnvelopeExtractionError(f"{what}: eplusout.eio has no vertices (Output:Surfaces:List "
                                      "DetailsWithVertices missing from the run?)") from None
    return corners


def shading_geometry(eio_text: str) -> tuple[dict[str, np.ndarray], list[np.ndarray]]:
    """The sun-exposed faces' polygons by name (windows and opaque surfaces) and the shading surfaces' polygons of
    an eio with vertices; EnergyPlus's mirrored copies ('Mir-', its way of casting shadows from both faces) left
    out."""
    lines = eio_text.splitlines()
    surface_names = _header(lines, "HeatTransfer Surface")
    shading_names = _header(lines, "Shading Surface")
    exposure = surface_names.index("SunExposure") + 1
    faces, shades = {}, []
    for line in lines:
        f = _fields(line)
        if f[0] == "HeatTransfer Surface" and f[exposure].casefold() == "sunexposed":
            faces[f[1].upper()] = _polygon(f, surface_names, f"surface {f[1]}")
        elif f[0] == "Shading Surface" and not f[1].upper().startswith("MIR-"):
            shades.append(_polygon(f, shading_names, f"shading surface {f[1]}"))
    return faces, shades


def _shading_group(face: Element | Window) -> str:
    """The solar group a shaded face shares with its zone's faces of its kind and orientation."""
    kind = "window" if isinstance(face, Window) else "opaque"
    return f"{kind} {face.zone} {round(face.azimuth, 1):g} {round(face.tilt, 1):g}"


def shade_faces(envelope: EnvelopeData, sunlit: dict[str, np.ndarray], eio_text: str, latitude: float,
                longitude: float, time_zone: float
                ) -> tuple[EnvelopeData, dict[str, list[float]], dict[str, tuple[float, float]]]:
    """The envelope with its shaded faces in shading groups, and each group's hourly sunlit fraction and sky shares.

    sunlit: EnergyPlus's hourly sunlit fraction of each sun-exposed face. A face is shaded where the building itself
    or its shading surfaces cast a shadow on it (`solar.shaded_faces`); it shares a group with its zone's faces of
    its kind and orientation (those merge into one face of the network), whose sunlit fraction and shares of the
    isotropic sky and horizon (`shading.sky_shading`: the building's other sun-exposed surfaces and its shading
    surfaces block the sky) are their area-weighted means, as the light they take in is their sum. A group's
    faces see that share of the sky in the long-wave too.
    """
    from bear_fmu.solar import shaded_faces

    faces: dict[str, Element | Window] = {e.name: e for e in envelope.elements if e.sunlit}
    faces.update({w.name: w for w in envelope.windows})
    series = {name: np.asarray(sunlit[name], dtype=float) for name in faces if name in sunlit}
    shaded = shaded_faces(latitude, longitude, time_zone,
                          {name: (faces[name].azimuth, faces[name].tilt, f) for name, f in series.items()})
    if not shaded:
        return envelope, {}, {}
    polygons, shades = shading_geometry(eio_text)
    blockers = {name: p for name, p in polygons.items() if not isinstance(faces.get(name), Window)}
    groups = {_shading_group(faces[name]) for name in shaded}
    members: dict[str, list[Element | Window]] = {}
    for name in series:
        if _shading_group(faces[name]) in groups:
            members.setdefault(_shading_group(faces[name]), []).append(faces[name])
    group_sunlit, group_sky = {}, {}
    for group, items in sorted(members.items()):
        area = np.array([f.area for f in items])
        group_sunlit[group] = (area @ np.stack([series[f.name] for f in items]) / area.sum()).tolist()
        skies = np.array([dataclasses.astuple(sky_shading(polygons[f.name], shades + [
            p for name, p in blockers.items() if name != f.name])) if f.name in shaded else (1.0, 1.0)
            for f in items])
        group_sky[group] = tuple(float(v) for v in area @ skies / area.sum())

    def shade(face):
        group = _shading_group(face)
        if face.name not in series or group not in group_sky:
            return face
        return dataclasses.replace(face, shading=group, sky_view=face.sky_view * group_sky[group][0])

    envelope = dataclasses.replace(envelope, elements=tuple(shade(e) if e.sunlit else e for e in envelope.elements),
                                   windows=tuple(shade(w) for w in envelope.windows))
    return envelope, group_sunlit, group_sky


def _position(tilt: float) -> str:
    """Where a surface's inside face is, from its outward tilt: floor (faces down outward), ceiling, wall."""
    if tilt > 135.0:
        return "floor"
    if tilt < 45.0:
        return "ceiling"
    return "wall"


def _panes(window: dict[str, float], u_value: float) -> int:
    """Glass panes of a window construction: its glazing layers, or for a simple-glazing layer by its U-value."""
    if window["layers"] > 1:
        return (window["layers"] + 1) // 2
    return 1 if u_value >= SINGLE_PANE_U else 2


def site_wind_profile(lines: list[str]) -> tuple[float, float, float]:
    """(factor, exponent, boundary layer m) of EnergyPlus's wind at height z, v(z) = v_met factor (z / d)^a,
    from the eio's 'Environment:Weather Station' and 'Site Atmospheric Variation' (the site's terrain)."""
    station = _records(lines, "Environment:Weather Station")[0]
    site = _records(lines, "Environment:Site Atmospheric Variation")[0]
    return (station_factor(float(_col(station, "Wind Sensor Height")), float(_col(station, "Wind Speed Profile Exponent")),
                           float(_col(station, "Wind Speed Profile Boundary"))),
            float(_col(site, "Wind Speed Profile Exponent")), float(_col(site, "Wind Speed Profile Boundary")))


def _vertices(obj: dict[str, Any]) -> np.ndarray:
    """The (k, 3) vertices of an epJSON surface: a "vertices" list, or numbered fields (fenestration)."""
    if "vertices" in obj:
        return np.array([[v[f"vertex_{c}_coordinate"] for c in "xyz"] for v in obj["vertices"]], dtype=float)
    count = sum(1 for key in obj if key.startswith("vertex_") and key.endswith("_x_coordinate"))
    return np.array([[obj[f"vertex_{i}_{c}_coordinate"] for c in "xyz"] for i in range(1, count + 1)], dtype=float)


def _outer_roughness(model: dict[str, Any], construction: str) -> float:
    """R_f of a construction's outside layer: its material's roughness (glazing: very smooth)."""
    constructions = {k.upper(): v for k, v in model.get("Construction", {}).items()}
    layer = constructions[construction.upper()]["outside_layer"].upper()
    for kind in ("Material", "Material:NoMass"):
        for name, material in model.get(kind, {}).items():
            if name.upper() == layer:
                return ROUGHNESS[material["roughness"].lower()]
    if any(name.upper() == layer for kind in model if kind.startswith("WindowMaterial:") for name in model[kind]):
        return ROUGHNESS["verysmooth"]
    raise EnvelopeExtractionError(f"construction {construction}: outside layer {layer} has no roughness")


def _outside_algorithm(model: dict[str, Any]) -> str:
    """The model's exterior convection algorithm, upper case (EnergyPlus's default: DOE-2)."""
    declared = next(iter(model.get("SurfaceConvectionAlgorithm:Outside", {}).values()), {})
    return str(declared.get("algorithm", "DOE-2")).upper()


def _outdoor_faces(model: dict[str, Any]) -> Iterator[tuple[str, float, float, float]]:
    """(upper-case name, roughness multiplier R_f of its construction's outer layer, perimeter m and gross area m2
    of its (base) surface) of each outdoor surface, window and door."""
    surfaces = {k.upper(): v for k, v in model.get("BuildingSurface:Detailed", {}).items()}
    for name, obj in surfaces.items():
        if obj.get("outside_boundary_condition", "").lower() == "outdoors":
            yield (name, _outer_roughness(model, obj["construction_name"]), *polygon(_vertices(obj))[::-1])
    for name, obj in model.get("FenestrationSurface:Detailed", {}).items():
        base = surfaces.get(obj["building_surface_name"].upper())
        if base is not None and base.get("outside_boundary_condition", "").lower() == "outdoors":
            yield (name.upper(), _outer_roughness(model, obj["construction_name"]), *polygon(_vertices(base))[::-1])


def forced_convection(model: dict[str, Any]) -> dict[str, float]:
    """TARP's forced convection per outdoor face (upper-case surface, window or door name): 2.537 R_f sqrt(P / A)
    in W/m2K per sqrt(m/s) of the wind at the face, P and A the perimeter and gross area of the (base) surface,
    R_f the roughness of the face's construction's outer layer (EnergyPlus's TARP exterior algorithm). Empty
    where the model's exterior algorithm is another (EnergyPlus's default DOE-2, say): its films stay fixed."""
    if _outside_algorithm(model) != "TARP":
        return {}
    return {name: tarp_forced(roughness, perimeter, area) for name, roughness, perimeter, area in _outdoor_faces(model)}


def doe2_roughness(model: dict[str, Any]) -> dict[str, float]:
    """Per outdoor face its roughness multiplier R_f where the model's exterior algorithm is DOE-2 (declared, or
    EnergyPlus's default), whose films are then DOE-2's at the mean wind; empty under any other algorithm."""
    if _outside_algorithm(model) != "DOE-2":
        return {}
    return {name: roughness for name, roughness, _, _ in _outdoor_faces(model)}


def parse_envelope(eio_text: str, zone_volumes: dict[str, float], zone_heights: dict[str, float],
                   wind_speed: float, forced: dict[str, float] | None = None,
                   doe2: dict[str, float] | None = None, glazing: dict[str, Simple | None] | None = None
                   ) -> EnvelopeData:
    """The envelope of a building from the text of its eplusout.eio (see the module docstring).

    zone_heights: centroid height of each zone (m), where its exterior films see the wind; wind_speed: the
    weather file's mean wind speed (m/s), for the films of the state matrix; forced: `forced_convection` of the
    model, for the films that follow the hour's wind (None: films fixed at the mean); doe2: `doe2_roughness` of
    the model, whose faces' fixed films are DOE-2's (the others': ISO 6946's); glazing: `glazing_materials` of the
    model, the glass layers whose own angular optics the windows take.
    """
    doe2 = doe2 or {}

    def film(name: str, wind: float, emissivity: float, tilt: float) -> float:
        """A face's exterior film of the state matrix (m2K/W)."""
        if name in doe2:
            return doe2_film(doe2[name], wind, emissivity, math.cos(math.radians(tilt)))
        return outside_film(wind, emissivity)

    lines = eio_text.splitlines()
    constructions = parse_constructions(lines)
    windows_by_construction = _window_constructions(lines, glazing)
    surfaces = _surfaces(lines)
    factor, exponent, boundary_layer = site_wind_profile(lines)
    by_name = {s["Surface Name"].upper(): s for s in surfaces}
    elements: list[Element] = []
    windows: list[Window] = []
    for s in surfaces:
        name = s["Surface Name"].upper()
        cls = s["Surface Class"].casefold()
        zone = s["zone"].upper()
        construction = _col(s, "Construction").upper()
        area = float(_col(s, "Area (Net)"))
        azimuth, tilt = float(_col(s, "Azimuth")), float(_col(s, "Tilt"))
        boundary = s["ExtBoundCondition"].upper()
        sunlit = s["SunExposure"].casefold() == "sunexposed"
        sky_view = float(s["ViewFactorToSky"])
        if area <= 0:
            continue
        # v_z / v_met; a NoWind face (a raised floor, a roof under a deck) sees none: EnergyPlus gives it still air.
        profile = (wind_profile(factor, exponent, boundary_layer, zone_heights[zone])
                   if s["WindExposure"].casefold() == "windexposed" else 0.0)
        wind = wind_speed * profile
        forced_film = None if forced is None or name not in forced else forced_at_height(forced[name], profile)
        if cls in _WINDOW_CLASSES:
            w = windows_by_construction.get(construction)
            if w is None:
                raise EnvelopeExtractionError(f"window {name}: no WindowConstruction record for {construction}")
            if boundary != "EXTERNALENVIRONMENT":
                raise EnvelopeExtractionError(f"window {name}: interior windows are not supported")
            u = float(_col(s, "Nominal U (with film coefs)"))
            windows.append(Window(name=name, zone=zone, area=area, u_value=u, shgc=w["shgc"],
                                  transmittance=min(w["transmittance"], w["shgc"]), azimuth=azimuth, tilt=tilt,
                                  panes=_panes(w, u), glass=w["glass"], simple=w["simple"], sky_view=sky_view,
                                  outside_resistance=film(name, wind, 0.84, tilt), forced_film=forced_film))
            continue
        c = constructions.get(construction)
        if c is None:
            raise EnvelopeExtractionError(f"surface {name}: no Construction CTF record for {construction}")
        a = c["absorptance"]
        common = dict(name=name, zone=zone, area=area, layers=tuple(c["layers"]), position=_position(tilt),
                      azimuth=azimuth, tilt=tilt, emissivity_out=a["thermal_out"], emissivity_in=a["thermal_in"],
                      solar_absorptance_in=a["solar_in"], solar_absorptance=a["solar_out"])
        if cls == "internal mass":
            common["position"] = "wall"
        if boundary == "EXTERNALENVIRONMENT":
            elements.append(Element(kind="exterior", sunlit=sunlit, sky_view=sky_view,
                                    outside_resistance=film(name, wind, a["thermal_out"], tilt),
                                    forced_film=forced_film,
                                    **common))
        elif boundary.casefold() in _GROUND_BOUNDARIES:
            elements.append(Element(kind="ground", **common))
        elif boundary == name:
            elements.append(Element(kind="adiabatic", **common))
        elif boundary in by_name:
            partner = by_name[boundary]
            # Each pair once, from its alphabetically first side. A surface whose partner faces another one (a
            # model's slip: OfficeLarge's top core wall names the bottom one's partner) is linked to the partner's
            # zone on its own, as EnergyPlus takes it: its outside face at the partner's inside face.
            if name < boundary or partner["ExtBoundCondition"].upper() != name:
                elements.append(Element(kind="interzone", other_zone=partner["zone"].upper(), **common))
        else:
            raise EnvelopeExtractionError(f"surface {name}: boundary condition {boundary!r} is not supported "
                                          "(outdoors, ground, another surface or adiabatic)")
    zones = tuple(zone_volumes)
    people = defaultdict(lambda: [0.0, 0.0])  # zone -> [people, people x radiant fraction]
    for r in _records(lines, "People Internal Gains Nominal", optional=True):
        n = float(_col(r, "Number of People"))
        people[_col(r, "Zone Name").upper()][0] += n
        people[_col(r, "Zone Name").upper()][1] += n * float(_col(r, "Fraction Radiant"))
    radiant = tuple(people[z][1] / people[z][0] if people[z][0] > 0 else 0.0 for z in zones)
    monthly = _records(lines, "Site:GroundReflectance", optional=True)
    reflectance = (DEFAULT_GROUND_REFLECTANCE if not monthly else
                   float(np.mean([float(_col(monthly[0], month)) for month in _MONTH_COLUMNS])))
    return EnvelopeData(zones=zones, volumes=tuple(zone_volumes[z] for z in zones), elements=tuple(elements),
                        windows=tuple(windows), ground_reflectance=reflectance, people_radiant_fraction=radiant)


def _site(hourly: dict[str, dict[str, np.ndarray]], name: str) -> np.ndarray:
    """The hourly values of a site variable (its one key)."""
    return next(iter(hourly[name].values()))


def _zone_names(model: dict[str, Any], target: str) -> list[str]:
    """Zones (upper case) a zone-or-ZoneList name stands for."""
    lists = {n.upper(): [z["zone_name"].upper() for z in o.get("zones", [])]
             for n, o in model.get("ZoneList", {}).items()}
    return lists.get(target.upper(), [target.upper()])


# Air flows between zones or through components the envelope physics has no model of: refused, by object type.
_UNSUPPORTED_AIRFLOW = ("ZoneMixing", "ZoneCrossMixing", "ZoneRefrigerationDoorMixing", "ZoneEarthtube",
                        "ZoneCoolTower:Shower", "ZoneThermalChimney", "ZoneInfiltration:EffectiveLeakageArea",
                        "ZoneInfiltration:FlowCoefficient", "AirflowNetwork:SimulationControl")
_INFILTRATION = "ZoneInfiltration:DesignFlowRate"
SUPPORTED_AIRFLOW = (f"{_INFILTRATION} and {_VENTILATION} with constant and wind terms (no temperature term), "
                     f"{_OPENING}")


def check_airflow(model: dict[str, Any]) -> None:
    """Refuse (EnvelopeExtractionError naming the object) the air flows whose rate depends on the zone's state.

    The envelope physics takes infiltration as EnergyPlus's hourly flow of the free-floating run: that is the
    model's own input only where the flow depends on the schedule and the weather alone (a DesignFlowRate object
    without a temperature term). A temperature term, a leakage area or flow coefficient (stack effect at the zone
    temperature), mixing between zones or an airflow network would feed EnergyPlus's temperatures into the model.
    """
    for kind in _UNSUPPORTED_AIRFLOW:
        for name in model.get(kind, {}):
            raise EnvelopeExtractionError(f"{kind} {name}: not supported by the envelope physics (its flow "
                                          f"depends on the zones' temperatures); supported: {SUPPORTED_AIRFLOW}")
    for name, obj in model.get(_INFILTRATION, {}).items():
        if float(obj.get("temperature_term_coefficient", 0.0)):
            raise EnvelopeExtractionError(f"{_INFILTRATION} {name}: a temperature term makes the flow depend on the "
                                          f"zone temperature; supported: {SUPPORTED_AIRFLOW}")


def ventilation_objects(model: dict[str, Any], zone_floor: dict[str, float], zone_volume: dict[str, float]
                        ) -> list[dict[str, Any]]:
    """The model's ZoneVentilation:DesignFlowRate objects, one entry per zone: design flow (m3/s), schedule,
    the coefficients of 1, |dT|, wind and wind^2, and the temperature limits (degC); and its
    ZoneVentilation:WindandStackOpenArea openings: area (m2), its fraction's schedule, effective angle (deg),
    height difference (m), effectiveness and discharge coefficient (None: autocalculated), maximum wind (m/s),
    the temperature limits."""
    out = []
    for name, obj in model.get(_VENTILATION, {}).items():
        if any(k.endswith("_schedule_name") and k != "schedule_name" for k in obj):
            raise EnvelopeExtractionError(f"{_VENTILATION} {name}: scheduled temperature limits are not supported")
        if float(obj.get("temperature_term_coefficient", 0.0)):
            raise EnvelopeExtractionError(f"{_VENTILATION} {name}: a temperature term makes the flow depend on "
                                          "the state; only constant and wind terms are supported")
        method = obj.get("design_flow_rate_calculation_method", "Flow/Zone")
        for zone in _zone_names(model, obj["zone_or_zonelist_or_space_or_spacelist_name"]):
            if method == "Flow/Zone":
                flow = float(obj["design_flow_rate"])
            elif method == "Flow/Area":
                flow = float(obj["flow_rate_per_floor_area"]) * zone_floor[zone]
            elif method == "AirChanges/Hour":
                flow = float(obj["air_changes_per_hour"]) * zone_volume[zone] / 3600.0
            else:
                raise EnvelopeExtractionError(f"{_VENTILATION} {name}: design flow method {method!r} is not supported")
            out.append({"zone": zone, "flow": flow, "schedule": obj["schedule_name"].upper(),
                        "constant": float(obj.get("constant_term_coefficient", 1.0)),
                        "wind": float(obj.get("velocity_term_coefficient", 0.0)),
                        "wind2": float(obj.get("velocity_squared_term_coefficient", 0.0)),
                        **_limits(obj)})
    for name, obj in model.get(_OPENING, {}).items():
        if any(k.endswith("_schedule_name") and k != "opening_area_fraction_schedule_name" for k in obj):
            raise EnvelopeExtractionError(f"{_OPENING} {name}: scheduled temperature limits are not supported")
        fixed = {key: (None if str(obj.get(key, "Autocalculate")).lower() == "autocalculate" else float(obj[key]))
                 for key in ("opening_effectiveness", "discharge_coefficient_for_opening")}
        out.append({"zone": _zone_names(model, obj["zone_or_space_name"])[0], "opening": float(obj["opening_area"]),
                    "schedule": obj["opening_area_fraction_schedule_name"].upper(),
                    "angle": float(obj.get("effective_angle", 0.0)), "height": float(obj.get("height_difference", 0.0)),
                    "effectiveness": fixed["opening_effectiveness"],
                    "discharge": fixed["discharge_coefficient_for_opening"],
                    "max_wind": float(obj.get("maximum_wind_speed", 40.0)), **_limits(obj)})
    return out


def _limits(obj: dict[str, Any]) -> dict[str, float]:
    """A ventilation object's temperature limits (degC), EnergyPlus's +-100 where not given."""
    return {field: float(obj.get(key, -NO_LIMIT if field in ("min_indoor", "min_outdoor", "delta") else NO_LIMIT))
            for key, field in _VENTILATION_LIMITS.items()}


def _ventilation(objects: list[dict[str, Any]], hourly: dict[str, dict[str, np.ndarray]],
                 wind_direction: np.ndarray | None) -> tuple[Ventilation, ...]:
    """Ventilation flows as conductances (W/K) when running (`bear_fmu.model.airflow`), v the wind at the zone's
    height (what EnergyPlus takes for ventilation), at the outdoor air density."""
    rho = air_density(_site(hourly, "Site Outdoor Air Barometric Pressure"),
                      _site(hourly, "Site Outdoor Air Drybulb Temperature"))
    out = []
    for o in objects:
        wind = hourly["Zone Outdoor Air Wind Speed"][o["zone"]]
        schedule = hourly[SCHEDULE_VALUE][o["schedule"]]
        limits = {k: o[k] for k in _VENTILATION_LIMITS.values()}
        if "opening" not in o:
            out.append(Ventilation(zone=o["zone"], conductance=design_flow_conductance(
                rho, o["flow"], schedule, o["constant"], o["wind"], o["wind2"], wind), **limits))
            continue
        c_w = o["effectiveness"]
        if c_w is None:
            if wind_direction is None:
                raise EnvelopeExtractionError(f"{_OPENING} in {o['zone']}: its effectiveness needs the wind direction")
            c_w = opening_effectiveness(wind_direction, o["angle"])
        conductance, stack = opening_conductances(rho, o["opening"], schedule, wind, o["max_wind"], c_w, o["height"])
        out.append(Ventilation(zone=o["zone"], conductance=conductance, stack=stack, discharge=o["discharge"],
                               **limits))
    return tuple(out)


def schedules_from_outputs(hourly: dict[str, dict[str, np.ndarray]], zones: tuple[str, ...],
                           ventilation: list[dict[str, Any]], n_hours: int = 8760,
                           wind: tuple[np.ndarray, np.ndarray] | None = None) -> Schedules:
    """Per-zone schedules (see `Schedules`) from the hourly outputs of `VARIABLES`, the ventilation objects and
    the weather file's hourly (wind speed m/s, direction deg)."""
    def get(name: str, zone: str) -> np.ndarray:
        return hourly[name].get(zone, np.zeros(n_hours))

    cols = {k: [] for k in ("convective", "radiant", "shortwave", "occupants", "activity", "infiltration")}
    for z in zones:
        occupants = get("Zone People Occupant Count", z)
        total = get("Zone People Total Heating Rate", z)
        cols["convective"].append(get("Zone Total Internal Convective Heating Rate", z)
                                  - get("Zone People Convective Heating Rate", z))
        cols["radiant"].append(get("Zone Total Internal Radiant Heating Rate", z)
                               - get("Zone People Radiant Heating Rate", z))
        cols["shortwave"].append(get("Zone Total Internal Visible Radiation Heating Rate", z))
        cols["occupants"].append(occupants)
        cols["activity"].append(np.divide(total, occupants, out=np.zeros(n_hours), where=occupants > 1e-9))
        cols["infiltration"].append(mass_flow_conductance(get("Zone Infiltration Mass Flow Rate", z)))
    deficit = sky_deficit(_site(hourly, "Site Outdoor Air Drybulb Temperature"), _site(hourly, "Site Sky Temperature"))
    speed, direction = (None, None) if wind is None else (np.asarray(w[:n_hours], dtype=float) for w in wind)
    return Schedules(zones=zones, sky_deficit=deficit, ventilation=_ventilation(ventilation, hourly, direction),
                     wind_speed=speed, wind_direction=direction, **{k: np.column_stack(v) for k, v in cols.items()})


def default_physics(source: Source | BuildingSpec) -> str:
    """The physics "auto" stands for: "envelope" where the building's EnergyPlus model can carry it, else "paper".

    A table report has no constructions or schedules: it keeps the paper's physics, which needs only the zone
    boxes. A spec: envelope if it carries the data. (A zone with a multiplier is one copy, as in EnergyPlus's
    heat balance.)
    """
    if isinstance(source, BuildingSpec):
        return "envelope" if ENVELOPE_KEY in source.extra else "paper"
    return "paper" if is_table_report(source) else "envelope"


class EnvelopeFallbackWarning(UserWarning):
    """The default physics fell back to paper: EnergyPlus could not give this building's envelope data."""


def load_for_physics(source: Source | BuildingSpec, weather: Source, settings: ModelSettings | None = None, *,
                     ground12: list[float] | None = None, progress: bool = True
                     ) -> tuple[BuildingSpec, ModelSettings]:
    """The spec a physics needs and the settings (None: the defaults) with "auto" made concrete.

    envelope: a spec carrying the envelope data as given, else the building's EnergyPlus year in this weather
    (`load_envelope_building`, cached; free-floating, or under ideal loads where EnergyPlus cannot float it).
    "auto" is envelope where `default_physics` allows it; where EnergyPlus runs the building neither way, or its
    model has what the envelope physics does not support, it warns (EnvelopeFallbackWarning) and takes
    paper. ValueError if the envelope physics is asked of a spec without its data or of a table report.
    """
    from bear_fmu.weather import resolve_weather

    settings = settings or ModelSettings()
    auto = settings.physics == AUTO
    if auto:
        settings = settings.resolved(default_physics(source) == "envelope")
    if settings.physics == "envelope":
        if isinstance(source, BuildingSpec):
            if ENVELOPE_KEY not in source.extra:
                raise ValueError(f"building {source.name!r} has no envelope data: pass a prototype name, IDF or "
                                 "epJSON, or a spec from bear_fmu.energyplus.envelope.load_envelope_building")
            site = source.extra.get(SITE_KEY, {}).get("weather_file")
            wanted = resolve_weather(weather).path.name
            if site is not None and site != wanted:  # its schedules and solar geometry are that weather's
                raise ValueError(f"the spec's envelope data were made for the weather {site}, not {wanted}")
            return source, settings
        if is_table_report(source):
            raise ValueError(f"the envelope physics needs an EnergyPlus model (a prototype name, IDF or epJSON), "
                             f"not the table report {Path(source).name}: it has no constructions or schedules")
        try:
            return load_envelope_building(source, weather, ground12=ground12, progress=progress), settings
        except (EnergyPlusError, EnvelopeExtractionError) as error:
            if not auto:
                raise
            warnings.warn(EnvelopeFallbackWarning(
                f"{source}: no envelope data ({str(error).splitlines()[0]}); using the paper physics"), stacklevel=2)
            settings = settings.with_(physics="paper")
    return (source if isinstance(source, BuildingSpec) else load_building(source, progress=progress)), settings


def _model_facts(source: Source, work: Path, spec: BuildingSpec | None, progress: bool
                 ) -> tuple[dict[str, Any], BuildingSpec, list[dict[str, Any]]]:
    """The model's epJSON (air flows checked), its `load_building` spec and its ventilation objects."""
    if spec is None:
        spec = load_building(source, progress=progress)
    model = load_model(_resolve(source)[1], work)
    check_airflow(model)
    volumes = {z.name.upper(): float(z.volume) for z in spec.zones}
    floors = {z.name.upper(): float(z.floor_area) for z in spec.zones}
    return model, spec, ventilation_objects(model, floors, volumes)


def _schedules(ventilation: list[dict[str, Any]]) -> list[str]:
    """The schedules whose hourly values the ventilation objects need."""
    return sorted({v["schedule"] for v in ventilation})


def run_envelope_model(source: Source, weather: Path, ground12: list[float], work: Path, *,
                       period: str = "01-01:12-31", progress: bool = True, spec: BuildingSpec | None = None
                       ) -> tuple[Path, BuildingSpec, list, dict[str, float]]:
    """Run the model over a period ('MM-DD:MM-DD') in `work`, uncached (`envelope_run.run_year`: free-floating,
    else under ideal loads); (output folder, spec, ventilation, the faces' forced convection `forced_convection`).

    The output folder holds eplusout.eio, eplustbl.htm (Envelope Summary) and eplusout.csv.
    spec: the source's `load_building` spec, when the caller has it already.
    """
    model, spec, ventilation = _model_facts(source, work, spec, progress)
    out = run_year(model, weather, ground12, work, _schedules(ventilation), period=period, progress=progress)[0]
    return out, spec, ventilation, forced_convection(model)


def envelope_from_run(out: Path, spec: BuildingSpec, wind_speed: float,
                      forced: dict[str, float] | None = None) -> EnvelopeData:
    """The envelope of a run's eplusout.eio, zone volumes and heights from the spec, at a mean wind speed (m/s);
    forced: the faces' `forced_convection`."""
    return _envelope((out / "eplusout.eio").read_text(errors="replace"), spec, wind_speed, forced)


def _envelope(eio: str, spec: BuildingSpec, wind_speed: float, forced: dict[str, float] | None,
              doe2: dict[str, float] | None = None, glazing: dict[str, Simple | None] | None = None
              ) -> EnvelopeData:
    """The envelope of an eio text (`envelope_from_run`; doe2, glazing: `parse_envelope`'s)."""
    return parse_envelope(eio, {z.name.upper(): float(z.volume) for z in spec.zones},
                          {z.name.upper(): float(z.z_centroid) for z in spec.zones}, wind_speed, forced, doe2,
                          glazing)


def extract(source: Source, weather: Path, ground12: list[float], *, progress: bool = True,
            spec: BuildingSpec | None = None, cache: bool = True) -> dict[str, Any]:
    """Envelope, schedules, the shading groups' hourly sunlit fractions and sky shading (`shade_faces`), and the
    run's protocol (JSON-compatible: {"envelope": ..., "schedules": ..., "sunlit": {group: [8760 values]},
    "sky_shading": {group: [isotropic, horizon]} (`bear_fmu.model.shading.SkyShading`), "run": {"protocol",
    "fallback_reason"}}) of a model in a weather; the EnergyPlus run's reports cached (`envelope_run.load_reports`) if `cache`.

    spec: the source's `load_building` spec, when the caller has it already.
    """
    from bear_fmu.weather import read_epw

    with tempfile.TemporaryDirectory(prefix="bear-fmu-envelope-") as tmp:
        model, spec, ventilation = _model_facts(source, Path(tmp), spec, progress)
        reports = load_reports(model, spec.source["sha256"], weather, sha256_file(weather), ground12,
                               _schedules(ventilation), Path(tmp), cache=cache, progress=progress)
    hourly = reports.hourly
    envelope = _envelope(reports.eio, spec, float(np.mean(_site(hourly, "Site Wind Speed"))),
                         forced_convection(model), doe2_roughness(model), glazing_materials(model))
    site = read_epw(weather)
    envelope, sunlit, skies = shade_faces(envelope, hourly.get(SUNLIT, {}), reports.eio, site.latitude,
                                          site.longitude, site.time_zone)
    epw = site.data
    schedules = schedules_from_outputs(hourly, envelope.zones, ventilation,
                                       wind=(epw["wind_speed"].to_numpy(), epw["wind_direction"].to_numpy()))
    return {ENVELOPE_KEY: envelope.to_dict(), SCHEDULES_KEY: schedules.to_dict(), SUNLIT_KEY: sunlit,
            SKY_SHADING_KEY: skies, RUN_KEY: {"protocol": reports.protocol, "fallback_reason": reports.fallback_reason}}


def envelope_code_digest() -> str:
    """A digest of the code that makes an envelope entry (extraction, protocols, runner, solar geometry, weather
    reader, the envelope, exterior, airflow and gains physics): part of its cache key."""
    from bear_fmu import solar, weather
    from bear_fmu.energyplus import envelope_run, ground, protocols, runner
    from bear_fmu.model import airflow, envelope, exterior, gains, glazing, shading

    return source_digest(sys.modules[__name__], envelope_run, protocols, runner, ground, solar, weather, envelope,
                         exterior, airflow, gains, shading, glazing)


def load_envelope_building(source: Source, weather: Source, *, ground12: list[float] | None = None,
                           cache: bool = True, progress: bool = True) -> BuildingSpec:
    """The spec of a building with the envelope physics' data in `extra`, for one weather (file or climate name).

    extra holds "envelope" (EnvelopeData), "schedules" (hourly gains and infiltration of the run), "solar"
    (the pvlib geometry of its orientations at the weather's site) and "site" (latitude, longitude, time zone,
    weather file). ground12: the monthly ground temperatures of the run (default: `resolve_ground`'s, the model's own
    where it has them).
    """
    from bear_fmu.energyplus.ground import resolve_ground
    from bear_fmu.solar import solar_geometry
    from bear_fmu.weather import read_epw, resolve_weather

    epw_path = resolve_weather(weather).path
    epw = read_epw(epw_path)
    ground = resolve_ground(source, epw, ground12)[0]
    spec = load_building(source, cache=cache, progress=progress)

    def build() -> dict[str, Any]:
        data = extract(source, epw_path, ground, progress=progress, spec=spec, cache=cache)
        envelope = EnvelopeData.from_dict(data[ENVELOPE_KEY])
        sunlit = {name: np.asarray(values) for name, values in data.pop(SUNLIT_KEY).items()}
        skies = {name: SkyShading(*values) for name, values in data.pop(SKY_SHADING_KEY).items()}
        solar = solar_geometry(epw.latitude, epw.longitude, epw.time_zone, opaque_groups(envelope.elements),
                               window_groups(envelope.windows), epw.data["dni"].to_numpy(),
                               epw.data["dhi"].to_numpy(), envelope.ground_reflectance, sunlit=sunlit,
                               sky_shading=skies)
        data[SOLAR_KEY] = solar.to_dict()
        data[SITE_KEY] = {"weather_file": epw_path.name, "latitude": epw.latitude, "longitude": epw.longitude,
                          "time_zone": epw.time_zone, "ground_temperatures": ground}
        return data

    if cache:
        ground_digest = hashlib.sha256(json.dumps(ground).encode()).hexdigest()[:12]
        variant = f"e{envelope_code_digest()}-w{sha256_file(epw_path)[:16]}-g{ground_digest}"
        # The spec's sha256 is that of the model file (see `load_building`).
        key = cache_key(energyplus_version(), spec.source["sha256"], variant)
        data = get_or_build_json(CACHE_NAMESPACE, key, build)
    else:
        data = build()
    return dataclasses.replace(spec, extra={**spec.extra, **data})
