"""The "envelope" physics: each zone an air node coupled to layered envelope elements with their own mass.

A linear RC network per building, built from EnergyPlus's own description of it (bear_fmu.energyplus.envelope),
SI units, temperatures in degC. Per zone i:

- air node:  C_a dT_a/dt = sum_s h_c,s A_s (T_s - T_a) + g_inf (T_out - T_a) + Q_conv,  C_a = rho_air c_air V;
- one element per construction x boundary x orientation of the zone's surfaces (exterior walls, roofs, doors,
  ground floors, inter-zone walls and floors with their exact partner zone, adiabatic surfaces, internal mass),
  a chain of its layers outside -> inside: a layer of resistance R (m2K/W) and capacity C (J/m2K) is n =
  clip(ceil(sqrt(R C / TAU_SLAB)), 1, MAX_SLABS) slabs, each a T-section R/2n -- node of A C/n -- R/2n; a
  layer lighter than C_MASSLESS is a pure resistance. Node k: C_k dT_k/dt = sum_j (T_j - T_k) / R_jk;
- its inside face s (massless): 0 = (T_last - T_s) A / R_tail + h_c A (T_a - T_s) + h_r A (T_star - T_s)
  + q_s, with h_r = 4 eps sigma T^3 (20 C) and the zone's radiant star node (massless) joining all its faces:
  0 = sum_s h_r,s A_s (T_s - T_star). In the state matrix h_c is TARP's natural convection at 1 K (H_CONV_*;
  horizontal faces by the element's heat-flow direction, `heat_flow_direction`); each step then moves it to
  TARP's at the face's own temperature difference (`natural_convection`, gains.py), and h_r to
  eps sigma (T_s^2 + T_star^2)(T_s + T_star) at the step's temperatures (`RadiantMaps`). q_s: the radiant gains
  (by area x emissivity), the short-wave ones (by area x solar absorptance; a window by area x (absorptance +
  transmittance), its transmitted part lost outside), the transmitted beam on the floors, which reflect their
  1 - absorptance of it as diffuse (`_distribution`), a window's transmitted diffuse light first on the faces it
  sees, by EnergyPlus's approximate view factors, what they reflect spread as diffuse (`_diffuse_in`), see
  gains.py;
- exterior elements: an outside face o (massless): 0 = (T_out - T_o) A / R_se + (T_1 - T_o) A / R_0
  + alpha A E_poa - eps F_sky beta A sigma (T_out^4 - T_sky^4) (sol-air, sky long-wave; R_se = `outside_film`,
  ISO 6946 at the surface's mean wind speed, in the state matrix, or where the model's exterior algorithm is
  DOE-2 (declared, or EnergyPlus's default) DOE-2's convection at that wind (`exterior.doe2_film`); where the model declares EnergyPlus's TARP
  exterior algorithm, each step moves the film to TARP's: natural convection at the face's own temperature
  difference plus Sparrow's forced 2.537 W_f R_f sqrt(P v_z / A) at the hour's wind (`windward_factor`), and
  the long-wave exchange with the air's temperature to eps sigma (T_s^2 + T_a^2)(T_s + T_a)); ground
  elements: the outside face at T_ground (EnergyPlus's F-factor and ground boundaries, no film); inter-zone
  elements end on the other zone's inside face; adiabatic elements and internal mass end adiabatically
  (EnergyPlus gives their two faces one temperature, so a symmetric construction acts as its half with an
  adiabatic mid-plane);
- windows (massless glazing): T_out -- R_se -- outside face -- R_glass (1/U less the rating's films) -- inside
  face -- (h_c: air, h_r: star); the sky loss at the outside face, the absorbed solar (SHGC - tau) at the inside;
- infiltration: its yearly mean conductance c_air m_dot in the matrices; the hour's deviation, and ventilation
  within its temperature limits, as heat at the air node (quasi-steady, gains.py).

The massless nodes m are eliminated exactly (Kron reduction): with the states s (zone air first, then the
element nodes), C_s dT_s/dt = -(G_ss - G_sm G_mm^-1 G_ms) T_s + (B_s - G_sm G_mm^-1 B_m) T_b + q_s + P q_m,
P = -G_sm G_mm^-1 and T_b = (T_out, T_ground): heat injected at a massless node reaches the states through P,
the rest flows straight to a boundary. The network is linear in the state and discretised exactly (ZOH); what
varies with the hour or the state (films, airflows beyond the mean, occupants' polynomial, as BEAR's occupant
heat) enters it as heat per node computed at each step's start (gains.py).
"""

from __future__ import annotations

import base64
import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import numpy as np

from .building import BuildingSpec
from .glazing import Pane, Simple, check_pane
from .network import RCNetwork, layers_of, sorted_zones
from .occupancy import LINEAR_T
from .settings import ModelSettings
from .statespace import N_WEATHER_INPUTS, StateSpace

# A window solar group: (azimuth, tilt, panes, shading, glass layers, part, simple), degrees (see `Window`);
# part ABSORBED for the light its glass layers absorb, whose angular share is their absorptance's, "" for the
# light they pass (and for a window without its layers, whose clear panes' transmittance stands for both).
WindowKey = tuple[float, float, int, str, tuple[Pane, ...], str, Simple | tuple[()]]
ABSORBED = "absorbed"


ENVELOPE_KEY = "envelope"  # BuildingSpec.extra key of the envelope description
SCHEDULES_KEY = "schedules"  # BuildingSpec.extra key of the hourly gains/infiltration schedules
SOLAR_KEY = "solar"  # BuildingSpec.extra key of the precomputed solar geometry

RHO_AIR = 1.2  # kg/m3, dry air at 20 C and sea level
C_AIR = 1006.0  # J/(kg K)
SIGMA = 5.670374419e-8  # W/(m2 K4)
T_MEAN_K = 293.15  # K: linearisation temperature of long-wave exchange
R_SE = 0.04  # m2K/W: the standard external surface resistance (ISO 6946), when no site film is given
# Natural convection inside (W/m2K): the TARP correlations (Walton; the prototypes' inside algorithm) at a
# surface-to-air difference of 1 K, the linear model's operating point: vertical 1.31 dT^(1/3); horizontal
# 9.482 dT^(1/3) / (7.238 - 1) when the heat flows upward (unstable air), 1.810 dT^(1/3) / (1.382 + 1)
# when it flows downward (stable). Which way heat flows through a horizontal element is fixed by where it
# is (`heat_flow_direction`); where that is open, the mean of the two.
H_CONV_WALL = 1.31
H_CONV_UP = 9.482 / (7.238 - 1.0)
H_CONV_DOWN = 1.810 / (1.382 + 1.0)
H_CONV_MIN = 0.1  # W/m2K: EnergyPlus's lower limit of convection coefficients
SPARROW = 2.537  # TARP's forced convection: h_f = 2.537 W_f R_f sqrt(P v_z / A) (Sparrow et al.)
C_MASSLESS = 1000.0  # J/m2K: a layer lighter than this stores no heat worth a state
TAU_SLAB = 7200.0  # s: target time constant R C of one slab of a layer
MAX_SLABS = 4

ELEMENT_KINDS = ("exterior", "ground", "interzone", "adiabatic")
INSIDE_POSITIONS = ("wall", "floor", "ceiling")


def encode_array(values: np.ndarray) -> dict[str, Any]:
    """A float array as JSON: shape and zlib-compressed little-endian float32, base64 (for long schedules)."""
    arr = np.ascontiguousarray(values, dtype="<f4")
    return {"shape": list(arr.shape), "f4_zlib_b64": base64.b64encode(zlib.compress(arr.tobytes(), 6)).decode()}


def decode_array(data: dict[str, Any] | list) -> np.ndarray:
    """The float64 array of `encode_array` output (a plain nested list is accepted too)."""
    if isinstance(data, list):
        return np.asarray(data, dtype=float)
    raw = zlib.decompress(base64.b64decode(data["f4_zlib_b64"]))
    return np.frombuffer(raw, dtype="<f4").astype(float).reshape(data["shape"])


def inside_film(position: str, thermal_absorptance: float, heat_flow: str | None = None) -> tuple[float, float]:
    """Inside (convective, radiative) coefficients in W/m2K of a surface at a position (wall/floor/ceiling),
    heat flowing "up", "down" or either way (None) through it."""
    if position == "wall":
        h_c = H_CONV_WALL
    else:
        h_c = {"up": H_CONV_UP, "down": H_CONV_DOWN}.get(heat_flow, 0.5 * (H_CONV_UP + H_CONV_DOWN))
    return h_c, 4.0 * thermal_absorptance * SIGMA * T_MEAN_K ** 3


def walton(up: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per face of normal's vertical component `up`: (sign of up, unstable coefficient 9.482 / (7.238 - |up|),
    stable coefficient 1.810 / (1.382 + |up|)), `natural_convection`'s factors of |dt|^(1/3)."""
    u = np.abs(up)
    return np.sign(up), 9.482 / (7.238 - u), 1.810 / (1.382 + u)


def natural_convection(dt: np.ndarray, up: np.ndarray, factors: tuple | None = None) -> np.ndarray:
    """TARP's natural convection (W/m2K) of faces dt K warmer than the air they face, whose normal (into that air)
    has vertical component `up` (1 facing up, -1 down, 0 vertical): Walton's 9.482 |dt|^(1/3) / (7.238 - |up|)
    where the air is unstable (dt up > 0), else 1.810 |dt|^(1/3) / (1.382 + |up|) (both 1.31 |dt|^(1/3) upright),
    no lower than EnergyPlus's limit H_CONV_MIN. factors: `walton(up)`, when the caller keeps them."""
    sign, unstable, stable = walton(up) if factors is None else factors
    a = np.cbrt(dt)
    h = np.where(a * sign > 0, unstable, stable)
    h *= np.abs(a)
    return np.maximum(h, H_CONV_MIN, out=h)


def angle_between(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """The angle between two compass directions (degrees), 0..180."""
    return np.abs((np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0)


def windward_factor(wind_direction: np.ndarray, azimuth: np.ndarray, up: np.ndarray) -> np.ndarray:
    """TARP's wind factor W_f: 1 for faces the wind meets within 100 deg of their normal and for (nearly)
    horizontal faces (|up| >= 0.98), 0.5 for leeward ones; directions in degrees clockwise from north, the wind's
    the direction it comes from. Broadcasts (hours, faces)."""
    return np.where((angle_between(wind_direction, azimuth) <= 100.0) | (np.abs(up) >= 0.98), 1.0, 0.5)


def heat_flow_direction(kind: str, position: str) -> str | None:
    """Which way heat mostly flows through a horizontal element: out of the zones through roofs and skylights
    ("up"), into the ground and out through exposed floors ("down"), upward through floors between zones
    (gains rise to the roof, the sink of a stack); None for walls and adiabatic elements."""
    if position == "wall" or kind == "adiabatic":
        return None
    if kind == "interzone":
        return "up"
    return "up" if position == "ceiling" else "down"


def outside_film(wind_speed: float, emissivity: float) -> float:
    """External surface resistance in m2K/W at a local wind speed (m/s): 1 / (4 + 4 v + 4 eps sigma T^3).

    ISO 6946:2017 Annex C's convective h_ce = 4 + 4 v plus the linearised long-wave coefficient.
    """
    return 1.0 / (4.0 + 4.0 * wind_speed + 4.0 * emissivity * SIGMA * T_MEAN_K ** 3)


def outside_convection(outside_resistance: float, emissivity: float) -> float:
    """The convective part (W/m2K) of an exterior film of `outside_resistance` (its linearised long-wave removed)."""
    return 1.0 / outside_resistance - 4.0 * emissivity * SIGMA * T_MEAN_K ** 3


def rated_films(u_value: float) -> tuple[float, float]:
    """(inside, outside) film resistances in m2K/W of a window's rated U (W/m2K), as EnergyPlus's simple glazing
    model takes them (Engineering Reference, simple window model): 1/(0.359073 ln U + 6.949915) inside (U < 5.85,
    else 1/(1.788041 U - 2.886625)) and 1/(0.025342 U + 29.163853) outside."""
    h_in = 0.359073 * math.log(u_value) + 6.949915 if u_value < 5.85 else 1.788041 * u_value - 2.886625
    return 1.0 / h_in, 1.0 / (0.025342 * u_value + 29.163853)


def sky_longwave_loss(sky_view: float, tilt: float, emissivity: float) -> float:
    """The share of the sky's long-wave deficit sigma (T_air^4 - T_sky^4) (W/m2) an outside surface loses.

    EnergyPlus's exchange eps sigma {F_gnd (T_air^4 - T_s^4) + F_sky [beta T_sky^4 + (1 - beta) T_air^4
    - T_s^4]} (ground at air temperature, beta = sqrt((1 + cos tilt) / 2)) is the film's linearised air term
    eps 4 sigma T^3 (T_air - T_s) less eps F_sky beta sigma (T_air^4 - T_sky^4).
    """
    beta = math.sqrt(0.5 * (1.0 + math.cos(math.radians(tilt))))
    return sky_view * beta * emissivity


@dataclass(frozen=True)
class Element:
    """An opaque element of one zone: layers outside -> inside as (R m2K/W, C J/m2K), area in m2.

    kind: "exterior" (outdoor air, sol-air), "ground" (outside face at T_ground), "interzone" (other side in
    `other_zone`), "adiabatic" (adiabatic surfaces, internal mass). position: where its inside face is
    (wall/floor/ceiling). Outside face: solar_absorptance (absorbs solar only when `sunlit`), emissivity_out,
    sky_view; azimuth/tilt in degrees (EnergyPlus's: azimuth clockwise from north, tilt 0 facing up). Inside
    face: emissivity_in, solar_absorptance_in. An inter-zone element's outside face is the other zone's inside face.
    outside_resistance: the exterior film in m2K/W (exterior elements), the state matrix's; forced_film: TARP's
    forced-convection factor of the outside face, 2.537 R_f sqrt(P v_z / (A v_met)) in W/m2K per sqrt(m/s) of the
    station's wind (None: the film stays at outside_resistance), see `forced_convection`. shading: where the
    building itself or its shading surfaces shade it, the name of its shading group (with its zone's faces of its
    kind and orientation), whose hourly sunlit fraction the solar geometry takes (a solar group of its own).
    """

    name: str
    kind: str
    zone: str
    area: float
    layers: tuple[tuple[float, float], ...]
    position: str = "wall"
    other_zone: str | None = None
    azimuth: float = 0.0
    tilt: float = 90.0
    sunlit: bool = False
    solar_absorptance: float = 0.0
    emissivity_out: float = 0.9
    sky_view: float = 0.0
    emissivity_in: float = 0.9
    solar_absorptance_in: float = 0.7
    outside_resistance: float = R_SE
    forced_film: float | None = None
    shading: str = ""

    def __post_init__(self) -> None:
        if self.kind not in ELEMENT_KINDS:
            raise ValueError(f"element {self.name!r}: kind must be one of {ELEMENT_KINDS}, got {self.kind!r}")
        if self.position not in INSIDE_POSITIONS:
            raise ValueError(f"element {self.name!r}: position must be one of {INSIDE_POSITIONS}")
        if not (self.area > 0 and self.layers):
            raise ValueError(f"element {self.name!r} needs a positive area and at least one layer")
        if (self.kind == "interzone") != (self.other_zone is not None):
            raise ValueError(f"element {self.name!r}: other_zone goes with kind 'interzone', and only with it")
        if any(r < 0 or c < 0 for r, c in self.layers):
            raise ValueError(f"element {self.name!r}: layer resistances and capacities must be >= 0")

    @property
    def resistance(self) -> float:
        """Layer resistance, face to face, in m2K/W (no films)."""
        return float(sum(r for r, _ in self.layers))

    @property
    def capacity(self) -> float:
        """Heat capacity per m2 in J/m2K."""
        return float(sum(c for _, c in self.layers))


@dataclass(frozen=True)
class Window:
    """Glazing of one zone: area (m2), rated U with films (W/m2K), SHGC and solar transmittance at normal
    incidence.

    glass: its glass layers, outside first, each (solar transmittance, front and back reflectance) at normal
    incidence, whose angular optics `bear_fmu.model.glazing` derives; simple: for a simple glazing system, its
    (U-factor W/m2K, SHGC), glass then its one equivalent layer, whose angular optics are the simple window
    model's; glass empty (its layers unknown): the angular transmittance of `panes` clear panes
    (bear_fmu.solar.pane_iam); azimuth/tilt in degrees;
    outside_resistance: the exterior film at the site in m2K/W (forced_film as for `Element`). The glazing's own
    resistance, face to face, is 1/U less the rating's films (`rated_films`). shading: as for `Element`.
    """

    name: str
    zone: str
    area: float
    u_value: float
    shgc: float
    transmittance: float
    azimuth: float
    tilt: float
    panes: int = 2
    glass: tuple[Pane, ...] = ()
    simple: Simple | tuple[()] = ()
    sky_view: float = 0.5
    emissivity: float = 0.84
    outside_resistance: float = R_SE
    forced_film: float | None = None
    shading: str = ""

    def __post_init__(self) -> None:
        if not (self.area > 0 and self.u_value > 0):
            raise ValueError(f"window {self.name!r} needs a positive area and U-value")
        if not 0 <= self.transmittance <= self.shgc <= 1:
            raise ValueError(f"window {self.name!r}: need 0 <= transmittance <= SHGC <= 1, got "
                             f"{self.transmittance}, {self.shgc}")
        for layer in self.glass:
            check_pane(layer, f"window {self.name!r}")
        if self.simple and len(self.glass) != 1:
            raise ValueError(f"window {self.name!r}: a simple glazing system is one equivalent layer, got "
                             f"{len(self.glass)}")
        if self.glass_resistance <= 0:
            raise ValueError(f"window {self.name!r}: U = {self.u_value} W/m2K is at or above its films' own")

    @property
    def glass_resistance(self) -> float:
        """Resistance of the glazing face to face in m2K/W: 1/U less the rating's films."""
        r_in, r_out = rated_films(self.u_value)
        return 1.0 / self.u_value - r_in - r_out


@dataclass(frozen=True)
class EnvelopeData:
    """A building's envelope: zone volumes (m3), elements, windows, ground reflectance, people's radiant share."""

    zones: tuple[str, ...]
    volumes: tuple[float, ...]
    elements: tuple[Element, ...]
    windows: tuple[Window, ...] = ()
    ground_reflectance: float = 0.2
    people_radiant_fraction: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if len(self.volumes) != len(self.zones):
            raise ValueError("envelope: one volume per zone is needed")
        known = {z.casefold() for z in self.zones}
        for item in (*self.elements, *self.windows):
            if item.zone.casefold() not in known:
                raise ValueError(f"envelope: {item.name!r} names unknown zone {item.zone!r}")
        for e in self.elements:
            if e.other_zone is not None and e.other_zone.casefold() not in known:
                raise ValueError(f"envelope: {e.name!r} names unknown other zone {e.other_zone!r}")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-compatible dict (inverse of `from_dict`)."""
        return {
            "zones": list(self.zones), "volumes": list(self.volumes),
            "elements": [{**e.__dict__, "layers": [list(l) for l in e.layers]} for e in self.elements],
            "windows": [{**w.__dict__, "glass": [list(p) for p in w.glass], "simple": list(w.simple)}
                        for w in self.windows],
            "ground_reflectance": self.ground_reflectance,
            "people_radiant_fraction": list(self.people_radiant_fraction),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "EnvelopeData":
        """An envelope from `to_dict` output."""
        return cls(
            zones=tuple(data["zones"]), volumes=tuple(float(v) for v in data["volumes"]),
            elements=tuple(Element(**{**e, "layers": tuple((float(r), float(c)) for r, c in e["layers"])})
                           for e in data["elements"]),
            windows=tuple(Window(**{**w, "glass": tuple(tuple(float(v) for v in p) for p in w.get("glass", ())),
                                    "simple": tuple(float(v) for v in w.get("simple", ()))})
                          for w in data.get("windows", [])),
            ground_reflectance=float(data.get("ground_reflectance", 0.2)),
            people_radiant_fraction=tuple(float(v) for v in data.get("people_radiant_fraction", [])),
        )


def slabs(layers: tuple[tuple[float, float], ...]) -> list[tuple[float, float]]:
    """The chain of a construction as (resistance before the node m2K/W, node capacity J/m2K) pairs plus a tail.

    Returns [(R_0, C_0), (R_1, C_1), ..., (R_n, 0.0)]: R_k lies between node k-1 (or the outside face) and
    node k; the last pair holds the resistance from the last node to the inside face.
    """
    chain: list[tuple[float, float]] = []
    pending = 0.0  # resistance accumulated since the last node
    for r, c in layers:
        if c < C_MASSLESS:
            pending += r
            continue
        n = int(min(MAX_SLABS, max(1, math.ceil(math.sqrt(r * c / TAU_SLAB)))))
        for _ in range(n):
            chain.append((pending + r / (2 * n), c / n))
            pending = r / (2 * n)
    chain.append((pending, 0.0))
    return chain


def half_if_symmetric(layers: tuple[tuple[float, float], ...]) -> tuple[tuple[float, float], ...]:
    """The outer half of a mirror-symmetric construction (cut through its middle), else the construction itself."""
    if tuple(reversed(layers)) != tuple(layers):
        return layers
    n = len(layers)
    half = list(layers[: n // 2])
    if n % 2:
        r, c = layers[n // 2]
        half.append((r / 2, c / 2))
    # Outside -> inside order: the cut (adiabatic) face first, the zone's face last.
    return tuple(half)


@dataclass
class _Net:
    """A growing RC network: nodes with capacities, conductances between them and to the two boundaries."""

    capacity: list[float] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    edges: list[tuple[int, int, float]] = field(default_factory=list)
    to_out: dict[int, float] = field(default_factory=dict)
    to_ground: dict[int, float] = field(default_factory=dict)

    def node(self, name: str, capacity: float = 0.0) -> int:
        """Add a node (J/K; 0 = massless) and return its index."""
        self.capacity.append(float(capacity))
        self.names.append(name)
        return len(self.capacity) - 1

    def link(self, a: int, b: int, g: float) -> None:
        """A conductance g (W/K) between nodes a and b."""
        if g > 0:
            self.edges.append((a, b, float(g)))

    def boundary(self, a: int, g: float, ground: bool = False) -> None:
        """A conductance g (W/K) from node a to outdoor air (or the ground)."""
        if g > 0:
            target = self.to_ground if ground else self.to_out
            target[a] = target.get(a, 0.0) + float(g)


@dataclass(frozen=True)
class EnvelopeNetwork:
    """The reduced model: capacitive nodes (zone air first) and how heat injected anywhere reaches them.

    G: conductance matrix of the states (W/K), b_out/b_ground: conductances to the boundaries (W/K) after
    reduction, c: capacities (J/K), inject: (n_states x n_all) map of heat injected at any node of the full
    network onto the states (identity on states, P on massless nodes; what P leaves of a watt flows straight
    to a boundary). node_index: full-network node by name; full_capacity (J/K), full_G (W/K) and full_b
    (n_all x 2, W/K to outdoors and ground): the network before reduction.
    """

    state_names: tuple[str, ...]
    c: np.ndarray
    G: np.ndarray
    b_out: np.ndarray
    b_ground: np.ndarray
    inject: np.ndarray
    node_index: dict[str, int]
    full_capacity: np.ndarray
    full_G: np.ndarray
    full_b: np.ndarray

    @property
    def n_states(self) -> int:
        """Number of states."""
        return len(self.c)


def window_film(w: Window) -> tuple[float, float]:
    """Inside (convective, radiative) coefficients of a window (W/m2K): a wall, or a skylight losing heat upward."""
    return inside_film("wall", w.emissivity) if w.tilt > 45 else inside_film("ceiling", w.emissivity, "up")


def window_absorptance(w: Window) -> float:
    """The solar absorptance of a window's glazing: its inward-flowing part SHGC - tau over the share of heat
    absorbed at its inside face that flows inward (steady state); taken for light from either side."""
    h_c, h_r = window_film(w)
    inward = 1.0 - 1.0 / ((h_c + h_r) * (w.outside_resistance + w.glass_resistance + 1.0 / (h_c + h_r)))
    return (w.shgc - w.transmittance) / inward


def _zone_lookup(data: EnvelopeData, order: list[str]) -> dict[str, int]:
    """Zone name (casefolded) -> state index of its air node."""
    positions = {z.casefold(): i for i, z in enumerate(order)}
    missing = [z for z in data.zones if z.casefold() not in positions]
    if missing:
        raise ValueError(f"envelope zones {missing} are not zones of the building spec")
    return positions


def _merge_key(e: Element) -> tuple:
    """Elements that may be lumped into one: same zone, boundary, construction, position and solar exposure."""
    orient = (round(e.azimuth, 1), round(e.tilt, 1)) if (e.sunlit or e.kind == "exterior") else ()
    return (e.kind, e.zone.casefold(), (e.other_zone or "").casefold(), e.layers, e.position, orient, e.sunlit,
            e.solar_absorptance, e.emissivity_out, round(e.sky_view, 2), e.emissivity_in, e.solar_absorptance_in,
            round(e.outside_resistance, 4), e.shading)


def _lump(items: tuple, key: Callable[[Any], tuple]) -> list:
    """Items (elements or windows) with an equal key lumped into one of summed area; the forced film, per m2, is
    area-weighted (None if either lacks it)."""
    groups: dict[tuple, Any] = {}
    for item in items:
        k = key(item)
        g = groups.get(k)
        if g is None:
            groups[k] = item
            continue
        forced = None if g.forced_film is None or item.forced_film is None else (
            (g.forced_film * g.area + item.forced_film * item.area) / (g.area + item.area))
        groups[k] = replace(g, area=g.area + item.area, forced_film=forced)
    return list(groups.values())


def merge_elements(elements: tuple[Element, ...]) -> list[Element]:
    """Lump elements with equal `_merge_key` into one of summed area (fewer states, same physics)."""
    return _lump(elements, _merge_key)


def merge_windows(windows: tuple[Window, ...]) -> list[Window]:
    """Lump a zone's windows of one glazing, orientation and film into one of summed area (same physics: their
    faces share every temperature)."""
    return _lump(windows, lambda w: (w.zone.casefold(), w.u_value, w.shgc, w.transmittance, round(w.azimuth, 1),
                                     round(w.tilt, 1), w.panes, w.glass, w.simple, round(w.sky_view, 2), w.emissivity,
                                     round(w.outside_resistance, 4), w.forced_film is None, w.shading))


def window_group(w: Window, part: str = "") -> WindowKey:
    """A window's solar group of its transmitted light, or (part ABSORBED) of what its glass layers absorb."""
    return (round(w.azimuth, 1), round(w.tilt, 1), w.panes, w.shading, w.glass, part if w.glass else "",
            w.simple)


def window_key(key: tuple | list) -> WindowKey:
    """A window group key from its items (JSON lists too); shading, glass, part and simple may be left off."""
    glass = tuple(tuple(float(v) for v in p) for p in key[4]) if len(key) > 4 else ()
    return (float(key[0]), float(key[1]), int(key[2]), str(key[3]) if len(key) > 3 else "", glass,
            str(key[5]) if len(key) > 5 else "", tuple(float(v) for v in key[6]) if len(key) > 6 else ())


def window_groups(windows: tuple[Window, ...]) -> list[WindowKey]:
    """The windows' distinct solar groups (`window_group`): one angular series each."""
    return sorted({window_group(w, part) for w in windows for part in ("", ABSORBED)})


OpaqueKey = tuple[float, float, str]  # azimuth, tilt, shading


def opaque_group(e: Element) -> OpaqueKey:
    """A sunlit opaque element's solar group: its orientation and shading."""
    return (round(e.azimuth, 1), round(e.tilt, 1), e.shading)


def opaque_key(key: tuple | list) -> OpaqueKey:
    """An opaque group key from its items (JSON lists too); shading may be left off."""
    return (float(key[0]), float(key[1]), str(key[2]) if len(key) > 2 else "")


def opaque_groups(elements: tuple[Element, ...]) -> list[OpaqueKey]:
    """Distinct (azimuth, tilt, shading) of the sunlit opaque elements: one incident irradiance series each."""
    return sorted({opaque_group(e) for e in elements if e.sunlit})


@dataclass(frozen=True)
class SolarMaps:
    """Where irradiance is absorbed in the full network (W per W/m2, n_all x groups): opaque groups, window
    groups (beam, diffuse); and the sky's long-wave loss (W per W/m2 of sky deficit)."""

    opaque: np.ndarray
    window_beam: np.ndarray
    window_diffuse: np.ndarray
    sky_loss: np.ndarray


@dataclass(frozen=True)
class ZoneMaps:
    """Per zone, where 1 W of each kind of gain is absorbed in the full network (n_all x n_zones)."""

    convective: np.ndarray
    radiant: np.ndarray
    shortwave: np.ndarray


@dataclass(frozen=True)
class FilmMaps:
    """The convective films that follow the hour and the state (TARP), one per face of the full network.

    Inside faces first. node: the face's node; air: the zone whose air it faces (-1: outdoors); area (m2);
    nominal: its coefficient in the state matrix (W/m2K); up: the vertical component of its normal into that air;
    forced: TARP's forced-convection factor (W/m2K per sqrt(m/s) of the station's wind; 0 inside); azimuth (deg)
    for the wind factor; emissivity: outside, the long-wave emissivity whose exchange with the air's temperature
    follows the face's own temperature (0 inside: the linearised exchange stays). See gains.py for how the hour's
    coefficient enters.
    """

    node: np.ndarray
    air: np.ndarray
    area: np.ndarray
    nominal: np.ndarray
    up: np.ndarray
    forced: np.ndarray
    azimuth: np.ndarray
    emissivity: np.ndarray


@dataclass(frozen=True)
class RadiantMaps:
    """The inside long-wave links, face -- zone's radiant star node, whose coefficient follows the temperatures:
    per link the face's node, the star's node, the zone, the area (m2) and the face's emissivity. In the state
    matrix 4 eps sigma T^3 at 20 C; each step eps sigma (T_f^2 + T_*^2)(T_f + T_*) (gains.py)."""

    face: np.ndarray
    star: np.ndarray
    zone: np.ndarray
    area: np.ndarray
    emissivity: np.ndarray


@dataclass(frozen=True)
class EnvelopeModel:
    """The envelope physics of one building: state space, reduced network and the gain/solar maps.

    infiltration_mean: the mean infiltration conductance in the state matrix, W/K per zone; network: the
    zone-level summary (steady-state conductances, air capacities) for code that reads an RCNetwork.
    """

    ss: StateSpace
    net: EnvelopeNetwork
    zones: ZoneMaps
    solar: SolarMaps
    infiltration_mean: np.ndarray
    opaque_groups: tuple[OpaqueKey, ...]
    window_groups: tuple[WindowKey, ...]
    people_radiant_fraction: np.ndarray
    network: RCNetwork
    films: FilmMaps
    radiant: RadiantMaps


def _attach(net: _Net, e: Element, prev: int | None, prev_is_boundary: bool, node: int, r: float, where: str) -> None:
    """Join node to the chain's previous node (or the ground boundary) through r m2K/W of element e."""
    if not prev_is_boundary and prev is None:
        return  # an adiabatic chain's first node: nothing behind it
    if r <= 0:
        raise ValueError(f"element {e.name!r}: no resistance {where}")
    if prev_is_boundary:
        net.boundary(node, e.area / r, ground=True)
    else:
        net.link(prev, node, e.area / r)


def _facing(item: Element | Window) -> tuple[float, float] | None:
    """The (azimuth, tilt) a face looks away from, where the element keeps it: exterior elements and windows (the
    others are lumped across orientations, `_merge_key`, and take part in every view)."""
    if isinstance(item, Element) and item.kind != "exterior":
        return None
    return round(item.azimuth, 1), round(item.tilt, 1)


class _Face(NamedTuple):
    """An inside face of a zone as its light and long-wave gains see it: its node, area x thermal emissivity,
    area x solar absorptance, floor area (0 but for floors), area, facing (`_facing`) and solar transmittance (a
    window's, whose transmitted share of the light it takes leaves the zone; 0 for the elements)."""

    node: int
    emittance: float
    absorptance: float
    floor: float
    area: float
    facing: tuple[float, float] | None
    transmittance: float = 0.0


def _view_shares(window: _Face, faces: list[_Face]) -> list[tuple[_Face, float]]:
    """(face, share) of the diffuse light a window lets in that first reaches each of its zone's faces:
    EnergyPlus's approximate view factors (a face sees every other face but those looking its way, in proportion
    to area: F_ij = A_j / S_i, S_i the area it sees), made reciprocal as A_i F_ij = A_j F_ji by their mean and
    scaled to one (its interior solar distribution of a window's transmitted diffuse light)."""
    total = sum(f.area for f in faces)

    def seen(face: _Face) -> float:
        """The area a face sees."""
        return total - (face.area if face.facing is None else sum(f.area for f in faces if f.facing == face.facing))

    s_w = seen(window)
    raw = [(f, f.area * (1.0 / s_w + 1.0 / seen(f)) / 2.0) for f in faces
           if f.node != window.node and (f.facing is None or f.facing != window.facing) and seen(f) > 0]
    norm = sum(share for _, share in raw)
    return [(f, share / norm) for f, share in raw] if s_w > 0 and norm > 0 else []


def _add_elements(net: _Net, data: EnvelopeData, order: list[str], air: list[int], star: list[int],
                  faces: list[tuple], links: list[tuple]) -> tuple[list[tuple[Element, int, int | None]],
                                                                   dict[int, list[_Face]]]:
    """Add every (merged) element's chain; returns (element, inside node, outside node) and per-zone surfaces
    (`_Face`s). faces: gets a `FilmMaps` row per face with a varying film; links: a `RadiantMaps` row per inside
    face.
    """
    zone_of = _zone_lookup(data, order)
    placed: list[tuple[Element, int, int | None]] = []
    surfaces: dict[int, list[_Face]] = {i: [] for i in range(len(order))}

    def inside_node(e: Element, zone: int, label: str, up: float) -> int:
        """An inside surface node of element e in a zone, joined to its air and star nodes; `up` as in FilmMaps."""
        node = net.node(f"{label}:in[{order[zone]}]")
        h_c, h_r = inside_film(e.position, e.emissivity_in, heat_flow_direction(e.kind, e.position))
        net.link(node, air[zone], h_c * e.area)
        net.link(node, star[zone], h_r * e.area)
        links.append((node, star[zone], zone, e.area, e.emissivity_in))
        surfaces[zone].append(_Face(node, e.area * e.emissivity_in, e.area * e.solar_absorptance_in,
                                    e.area if e.position == "floor" else 0.0, e.area, _facing(e)))
        faces.append((node, zone, e.area, h_c, up, 0.0, 0.0, 0.0))
        return node

    for k, e in enumerate(merge_elements(data.elements)):
        zone = zone_of[e.zone.casefold()]
        label = f"E{k}:{e.name}"
        layers = half_if_symmetric(e.layers) if e.kind == "adiabatic" else e.layers
        chain = slabs(layers)
        # Build from the outside in: `prev` is the node the next resistance starts from.
        outside = None
        # EnergyPlus's tilt is that of the outward normal: the inside face looks the other way.
        up = math.cos(math.radians(e.tilt))
        if e.kind == "exterior":
            outside = net.node(f"{label}:out")
            net.boundary(outside, e.area / e.outside_resistance)
            if e.forced_film is not None:
                faces.append((outside, -1, e.area, outside_convection(e.outside_resistance, e.emissivity_out), up,
                              e.forced_film, e.azimuth, e.emissivity_out))
            prev, prev_is_boundary = outside, False
        elif e.kind == "ground":
            prev, prev_is_boundary = None, True
        elif e.kind == "interzone":
            other = zone_of[e.other_zone.casefold()]
            # The other zone's face has its own films (the position seen from there is mirrored).
            mirrored = {"floor": "ceiling", "ceiling": "floor"}.get(e.position, "wall")
            far_side = Element(**{**e.__dict__, "position": mirrored, "emissivity_in": e.emissivity_out,
                                  "solar_absorptance_in": e.solar_absorptance})
            prev = inside_node(far_side, other, label, up)
            prev_is_boundary = False
        else:  # adiabatic: the chain starts at a node with no other connection
            prev, prev_is_boundary = None, False
        for j, (r, c) in enumerate(chain[:-1]):
            node = net.node(f"{label}:m{j}", c * e.area)
            _attach(net, e, prev, prev_is_boundary, node, r, f"in front of its layer node {j}")
            prev, prev_is_boundary = node, False
        inside = inside_node(e, zone, label, -up)
        _attach(net, e, prev, prev_is_boundary, inside, chain[-1][0], "between its last layer and its inside face")
        placed.append((e, inside, outside))
    return placed, surfaces


def _reduce(net: _Net, n_zones: int) -> EnvelopeNetwork:
    """Kron-reduce the massless nodes; states keep their order (air nodes were added first)."""
    n = len(net.capacity)
    G = np.zeros((n, n))
    for a, b, g in net.edges:
        G[a, a] += g
        G[b, b] += g
        G[a, b] -= g
        G[b, a] -= g
    Bb = np.zeros((n, 2))
    for a, g in net.to_out.items():
        G[a, a] += g
        Bb[a, 0] += g
    for a, g in net.to_ground.items():
        G[a, a] += g
        Bb[a, 1] += g
    cap = np.array(net.capacity)
    s = cap > 0
    m = ~s
    if not np.all(s[:n_zones]):
        raise ValueError("every zone needs an air volume")
    Gmm = G[np.ix_(m, m)]
    try:
        X = np.linalg.solve(Gmm, np.hstack([G[np.ix_(m, s)], Bb[m]]))  # G_mm^-1 [G_ms, B_m]
    except np.linalg.LinAlgError:
        raise ValueError("the envelope network has a massless node with no path to a state or boundary") from None
    n_s = int(s.sum())
    Gms_red, Bm_red = X[:, :n_s], X[:, n_s:]
    Gsm = G[np.ix_(s, m)]
    G_red = G[np.ix_(s, s)] - Gsm @ Gms_red
    B_red = Bb[s] - Gsm @ Bm_red
    inject = np.zeros((n_s, n))
    inject[:, np.flatnonzero(s)] = np.eye(n_s)
    inject[:, np.flatnonzero(m)] = -Gsm @ np.linalg.inv(Gmm)
    return EnvelopeNetwork(
        state_names=tuple(nm for nm, keep in zip(net.names, s) if keep), c=cap[s], G=G_red,
        b_out=B_red[:, 0], b_ground=B_red[:, 1], inject=inject,
        node_index={nm: i for i, nm in enumerate(net.names)}, full_capacity=cap, full_G=G, full_b=Bb)


def _distribution(surfaces: list[_Face], n_all: int, which: str) -> np.ndarray:
    """Shares over the full network of what a zone's surfaces absorb of its 'radiant' (long-wave), 'shortwave'
    (diffuse) or 'beam' light; node -1: what leaves through its windows, in the total but placed nowhere.

    As EnergyPlus's (FullExterior): diffuse light is absorbed in proportion to area x solar absorptance, a
    window taking area x (its back transmittance, lost, + its absorptance); the beam falls on the floors (by
    area), which absorb their absorptance of it and reflect the rest as diffuse light; no floor: all diffuse.
    """
    w = np.zeros(n_all)
    if which == "beam":
        floors = [f for f in surfaces if f.floor > 0]
        area = sum(f.floor for f in floors)
        if area <= 0:
            return _distribution(surfaces, n_all, "shortwave")
        for f in floors:
            w[f.node] += f.absorptance / area
        return w + (1.0 - w.sum()) * _distribution(surfaces, n_all, "shortwave")
    total = 0
    for f in surfaces:  # a window's transmitted share is in the total, placed nowhere: it leaves
        total += f.emittance if which == "radiant" else f.absorptance
        total += 0.0 if which == "radiant" else f.area * f.transmittance
    for f in surfaces:
        if total > 0:
            w[f.node] += (f.emittance if which == "radiant" else f.absorptance) / total
    return w


def _diffuse_in(window: _Face, surfaces: list[_Face], uniform: np.ndarray, n_all: int) -> np.ndarray:
    """Shares over the full network of the diffuse light a window (its `_Face`) lets in, as EnergyPlus's interior
    solar distribution: first to the faces it sees (`_view_shares`), each absorbing its solar absorptance of it
    (a window its absorptance; its transmittance leaves), the rest reflected and spread as the zone's diffuse
    light (`uniform`, `_distribution`'s). Without a face to see, all of it uniform."""
    shares = _view_shares(window, surfaces)
    if not shares:
        return uniform
    out = np.zeros(n_all)
    reflected = 0.0
    for face, share in shares:
        absorbed = face.absorptance / face.area
        out[face.node] += share * absorbed
        reflected += share * max(1.0 - absorbed - face.transmittance, 0.0)  # a window's transmitted share leaves
    return out + reflected * uniform


def build_envelope_model(building: BuildingSpec, settings: ModelSettings,
                         infiltration_mean: dict[str, float] | None = None) -> EnvelopeModel:
    """The envelope model of a building whose spec carries `extra["envelope"]` (see module docstring).

    infiltration_mean: mean infiltration conductance in W/K by zone name (absent zones: none).
    """
    if ENVELOPE_KEY not in building.extra:
        raise ValueError(
            f"building {building.name!r} has no envelope data (BuildingSpec.extra['{ENVELOPE_KEY}']); load it with "
            "bear_fmu.energyplus.envelope.load_envelope_building")
    data = EnvelopeData.from_dict(building.extra[ENVELOPE_KEY])
    zones = sorted_zones(building)
    order = [z.name for z in zones]
    m = len(order)
    zone_of = _zone_lookup(data, order)
    volume = np.zeros(m)
    for name, v in zip(data.zones, data.volumes):
        volume[zone_of[name.casefold()]] = v
    if np.any(volume <= 0):
        bad = [order[i] for i in np.flatnonzero(volume <= 0)]
        raise ValueError(f"envelope zones without an air volume: {bad}")
    air_c = RHO_AIR * C_AIR * volume

    net = _Net()
    air = [net.node(f"air[{z}]", c) for z, c in zip(order, air_c)]
    star = [net.node(f"star[{z}]") for z in order]
    faces: list[tuple] = []
    links: list[tuple] = []
    placed, surfaces = _add_elements(net, data, order, air, star, faces, links)
    window_nodes: list[tuple[Window, _Face, int]] = []
    for k, w in enumerate(merge_windows(data.windows)):
        zone = zone_of[w.zone.casefold()]
        h_c, h_r = window_film(w)
        outside = net.node(f"W{k}:{w.name}:out")
        node = net.node(f"W{k}:{w.name}:in[{order[zone]}]")
        up = math.cos(math.radians(w.tilt))
        faces.append((node, zone, w.area, h_c, -up, 0.0, 0.0, 0.0))
        if w.forced_film is not None:
            faces.append((outside, -1, w.area, outside_convection(w.outside_resistance, w.emissivity), up,
                          w.forced_film, w.azimuth, w.emissivity))
        net.boundary(outside, w.area / w.outside_resistance)
        net.link(outside, node, w.area / w.glass_resistance)
        net.link(node, air[zone], h_c * w.area)
        net.link(node, star[zone], h_r * w.area)
        links.append((node, star[zone], zone, w.area, w.emissivity))
        face = _Face(node, w.area * w.emissivity, w.area * window_absorptance(w), 0.0, w.area, _facing(w),
                     w.transmittance)
        surfaces[zone].append(face)
        window_nodes.append((w, face, outside))
    g_inf = np.zeros(m)
    for name, value in (infiltration_mean or {}).items():
        if name.casefold() not in zone_of:
            raise ValueError(f"infiltration given for unknown zone {name!r}")
        g_inf[zone_of[name.casefold()]] = float(value)
    for i in range(m):
        net.boundary(air[i], g_inf[i])

    red = _reduce(net, m)
    n_all = len(net.capacity)
    n = red.n_states
    # Gains and solar are placed on the full network's nodes; `red.inject` carries them to the states.
    # Gains: convective at the air node; radiant and short-wave spread over the zone's surfaces.
    unit = np.eye(n_all)
    conv = unit[:, air]
    rad = np.column_stack([_distribution(surfaces[i], n_all, "radiant") for i in range(m)])
    sw = np.column_stack([_distribution(surfaces[i], n_all, "shortwave") for i in range(m)])
    beam = np.column_stack([_distribution(surfaces[i], n_all, "beam") for i in range(m)])

    # Solar: sol-air on sunlit opaque elements, transmitted and absorbed solar of windows.
    og = opaque_groups(data.elements)
    opaque = np.zeros((n_all, len(og)))
    sky = np.zeros(n_all)
    for e, _inside, outside in placed:
        if outside is None:
            continue
        col = unit[:, outside]
        if e.sunlit:
            opaque[:, og.index(opaque_group(e))] += e.solar_absorptance * e.area * col
        sky -= sky_longwave_loss(e.sky_view, e.tilt, e.emissivity_out) * e.area * col
    wg = window_groups(data.windows)
    w_beam = np.zeros((n_all, len(wg)))
    w_diff = np.zeros((n_all, len(wg)))
    for w, face, outside in window_nodes:
        zone = zone_of[w.zone.casefold()]
        g, a = wg.index(window_group(w)), wg.index(window_group(w, ABSORBED))
        # The absorbed, inward-flowing part (SHGC - tau) is injected at the glazing's inside face, scaled so
        # that in steady state the zone receives exactly it (the rest of the injection flows back out).
        absorbed = face.absorptance * unit[:, face.node]
        w_beam[:, g] += w.area * w.transmittance * beam[:, zone]
        w_diff[:, g] += w.area * w.transmittance * _diffuse_in(face, surfaces[zone], sw[:, zone], n_all)
        w_beam[:, a] += absorbed
        w_diff[:, a] += absorbed
        sky -= sky_longwave_loss(w.sky_view, w.tilt, w.emissivity) * w.area * unit[:, outside]

    # State space: inputs [T_out, T_ground, ghi, Q per state]; solar enters through Q (see gains.py).
    occ = settings.per_zone("full_occ", m, 0.0)
    A = -red.G / red.c[:, None]
    A[:m, :m] += (occ * LINEAR_T / (m * air_c))[:, None]
    B = np.zeros((n, N_WEATHER_INPUTS + n))
    B[:, 0] = red.b_out / red.c
    B[:, 1] = red.b_ground / red.c
    B[:, N_WEATHER_INPUTS:] = np.diag(1.0 / red.c)
    ss = StateSpace(A=A, B=B, state_names=tuple(f"T[{s}]" for s in red.state_names),
                    input_names=("T_out", "T_ground", "ghi") + tuple(f"Q[{s}]" for s in red.state_names),
                    n_zones=m)

    inside_first = sorted(faces, key=lambda f: f[1] < 0)  # the faces facing a zone's air, then the outside ones
    prf = np.zeros(m)
    for name, f in zip(data.zones, data.people_radiant_fraction):
        prf[zone_of[name.casefold()]] = f
    return EnvelopeModel(
        ss=ss, net=red, zones=ZoneMaps(conv, rad, sw), solar=SolarMaps(opaque, w_beam, w_diff, sky),
        infiltration_mean=g_inf, opaque_groups=tuple(og), window_groups=tuple(wg),
        people_radiant_fraction=prf, network=_summary_network(data, zones, air_c, g_inf, zone_of),
        films=FilmMaps(*(np.array([f[i] for f in inside_first], dtype=int if i < 2 else float).reshape(-1)
                         for i in range(8))),
        radiant=RadiantMaps(*(np.array([link[i] for link in links], dtype=int if i < 3 else float).reshape(-1)
                              for i in range(5))))


def _summary_network(data: EnvelopeData, zones: tuple, air_c: np.ndarray, g_inf: np.ndarray,
                     zone_of: dict[str, int]) -> RCNetwork:
    """The zone-level view of the envelope (steady-state conductances in W/K) for code that reads an RCNetwork."""
    m = len(zones)
    K = np.zeros((m, m))
    k_out = g_inf.copy()
    g = np.zeros(m)
    window = np.zeros(m)
    for e in data.elements:
        i = zone_of[e.zone.casefold()]
        h_c, h_r = inside_film(e.position, e.emissivity_in, heat_flow_direction(e.kind, e.position))
        r_in = 1.0 / (h_c + h_r)
        if e.kind == "exterior":
            k_out[i] += e.area / (e.outside_resistance + e.resistance + r_in)
        elif e.kind == "ground":
            g[i] += e.area / (e.resistance + r_in)
        elif e.kind == "interzone":
            j = zone_of[e.other_zone.casefold()]
            ua = e.area / (2 * r_in + e.resistance)
            K[i, j] += ua
            K[j, i] += ua
    for w in data.windows:
        i = zone_of[w.zone.casefold()]
        h_c, h_r = window_film(w)
        k_out[i] += w.area / (w.outside_resistance + w.glass_resistance + 1.0 / (h_c + h_r))
        window[i] += w.area
    return RCNetwork(zones=zones, K=K, k_out=k_out, g=g, c=air_c, window=window, layer=layers_of(zones))
