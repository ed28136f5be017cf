"""Heat per state node of the envelope physics: internal gains, occupants, infiltration and solar.

Per zone i and step (schedules are hourly means, held over their hour):
- lights/equipment (EnergyPlus's hourly schedule of one run): convective Q_c at the air node, long-wave
  radiant Q_r over the zone's surfaces by area x emissivity, short-wave (visible) Q_v by area x solar
  absorptance;
- occupants: n people of activity m (W/person) give n clip(q_p(m, T_i), 0, m), q_p EnergyPlus's sensible
  polynomial at the zone air temperature, a fraction f_r radiant, the rest convective;
- airflows from outdoors: the hour's infiltration conductance g(t) (W/K), plus that of each ventilation
  object whose temperature limits the zone and outdoor air meet at the step's start (an opening's with its
  stack effect at the step's start temperatures, see Ventilation), differs from the
  yearly mean infiltration g_mean in the state matrix by dg. The air node settles within minutes, so it is
  taken as quasi-steady: with G_a its total conductance in the model and T_0 the temperature the model's
  balance of the air node gives from the other states, the boundaries and the heat reaching it,
  the extra flow dg moves it to (G_a T_0 + dg T_out) / (G_a + dg), which takes the heat
  dg G_a / (G_a + dg) (T_out - T_0), injected at the air node. Exact for a massless air node, bounded however
  large dg is (a door opening, an exhaust fan), and free of the air node's own fast feedback, where an
  explicit dg (T_out - T_i) would overshoot and oscillate;
- solar, per orientation group g (incident irradiance from DNI, DHI, GHI in W/m2 and the precomputed,
  pvlib-derived geometry, interpolated linearly in time):
  opaque  E_g = DNI cos+(theta_g) + DHI F_sky,g + GHI rho_g F_gnd,g, absorbed alpha A E_g at the outside face;
  windows E_b = DNI cos+(theta) IAM(theta), E_d = DHI F_sky IAM_sky + GHI rho F_gnd IAM_gnd:
  transmitted tau A E_b onto the floors, tau A E_d spread like short-wave gains, (SHGC - tau) A E at the glazing;
- the long-wave loss of exterior surfaces to the sky, proportional to the hour's sky deficit
  sigma (T_out^4 - T_sky^4) (a site series of the schedules, see envelope.py);
- the films (envelope.py's FilmMaps): per face, the coefficient of the hour and state (TARP's natural
  convection at the face's temperature difference from the air it faces at the step's start; outside also
  the forced convection at the hour's wind and the long-wave exchange at the face's temperature) less the
  state matrix's gives a conductance change dg, taken quasi-steady like the airflows: the face, at the
  temperature T_f the network gives it (own conductance G_f), takes s (T_other - T_f) with
  s = dg / (1 + dg / G_f); outside T_other = T_out; inside, the zone's faces and its air (G_a) settle
  together from the air's own balance T_0 (with the hour's airflow dg_a), T_a = (G_a T_0 + dg_a T_out +
  sum s T_f) / (G_a + dg_a + sum s), the air losing what the faces take, which keeps the fast air node stable
  however many faces change at once; the inside long-wave links (face -- radiant star) likewise, eps sigma
  (T_f^2 + T_*^2)(T_f + T_*) at the step's temperatures less the matrix's value at 20 C, a zone's faces and
  star settling together. The coefficients follow the state alone, so the node heat stays affine in the
  step's air heat (through T_0), which the ideal controller and MPC rely on (`Step.response`).
All of it is one heat map (n_states x the step vector's tail) times a vector assembled per step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import sparse

from .envelope import (SIGMA, T_MEAN_K, EnvelopeModel, FilmMaps, OpaqueKey, decode_array, encode_array,
                       natural_convection, opaque_key, WindowKey, walton, window_key, windward_factor)
from .boundary import HOUR_S
from .occupancy import sensible_heat_in_t
from .step import _column
from .stepvector import StepLayout

KELVIN = 273.15
RADIANT_RANGE = (-30.0, 150.0)  # degC: the inside faces' temperatures the long-wave coefficient follows
SPARSE_FACES = 40_000  # entries of the faces' temperature map above which a sparse product pays
WIND_FIELDS = ("wind_speed", "wind_direction")  # the weather station's, m/s and deg clockwise from north
SCHEDULE_FIELDS = ("convective", "radiant", "shortwave", "occupants", "activity", "infiltration")
NO_LIMIT = 100.0  # degC: EnergyPlus's default temperature limits of ventilation are +-100


@dataclass(frozen=True, eq=False)
class Ventilation:
    """An outdoor airflow into one zone that runs only within temperature limits (ZoneVentilation).

    conductance (n_h,): c_air times the hour's mass flow when running, W/K. It runs while
    min_indoor <= T_zone <= max_indoor, min_outdoor <= T_out <= max_outdoor and T_zone - T_out >= delta (degC).
    An opening (ZoneVentilation:WindandStackOpenArea) adds the stack effect: stack (n_h,) = c_air rho A F
    sqrt(g dH) in W/K per sqrt(K/K), the hour's conductance then sqrt(G_w^2 + (C_D stack sqrt(|dT| / T_zone))^2)
    with G_w = conductance (the wind's part), dT = T_zone - T_out, T_zone in K and C_D = `discharge`, or
    EnergyPlus's 0.40 + 0.0045 |dT| when None.
    """

    zone: str
    conductance: np.ndarray
    min_indoor: float = -NO_LIMIT
    max_indoor: float = NO_LIMIT
    min_outdoor: float = -NO_LIMIT
    max_outdoor: float = NO_LIMIT
    delta: float = -NO_LIMIT
    stack: np.ndarray | None = None
    discharge: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """A JSON-compatible dict."""
        return {**{k: getattr(self, k) for k in ("zone", "min_indoor", "max_indoor", "min_outdoor", "max_outdoor",
                                                  "delta", "discharge")}, "conductance": encode_array(self.conductance),
                **({} if self.stack is None else {"stack": encode_array(self.stack)})}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Ventilation":
        """A ventilation object from `to_dict` output."""
        return cls(**{**data, "conductance": decode_array(data["conductance"]),
                      **({"stack": decode_array(data["stack"])} if "stack" in data else {})})

    def running(self, t_zone: float | np.ndarray, t_out: float | np.ndarray) -> bool | np.ndarray:
        """Whether the flow runs at these temperatures (degC; arrays give one answer per element)."""
        return _runs(t_zone, t_out, *(getattr(self, k) for k in LIMITS))


LIMITS = ("min_indoor", "max_indoor", "min_outdoor", "max_outdoor", "delta")


def _runs(t_zone, t_out, min_indoor, max_indoor, min_outdoor, max_outdoor, delta):
    """Whether ventilation with these limits (degC, see Ventilation) runs; elementwise on arrays."""
    return ((min_indoor <= t_zone) & (t_zone <= max_indoor) & (min_outdoor <= t_out) & (t_out <= max_outdoor)
            & (t_zone - t_out >= delta))


@dataclass(frozen=True, eq=False)
class Schedules:
    """Hourly per-zone series, row k the mean over [k, k+1) h of the year, columns in `zones` order.

    convective, radiant, shortwave: lights and equipment heat in W; occupants: people; activity: W/person;
    infiltration: conductance to outdoor air in W/K (c_air times the mass flow). sky_deficit (n_h,): the
    site's long-wave sky deficit sigma (T_out^4 - T_sky^4) in W/m2. ventilation: temperature-controlled
    outdoor airflows. wind_speed, wind_direction (n_h,): the weather station's (m/s, deg clockwise from north,
    where the wind comes from), for the exterior films' forced convection.
    """

    zones: tuple[str, ...]
    convective: np.ndarray
    radiant: np.ndarray
    shortwave: np.ndarray
    occupants: np.ndarray
    activity: np.ndarray
    infiltration: np.ndarray
    sky_deficit: np.ndarray
    ventilation: tuple[Ventilation, ...] = ()
    wind_speed: np.ndarray | None = None
    wind_direction: np.ndarray | None = None

    def __post_init__(self) -> None:
        shape = (self.convective.shape[0], len(self.zones))
        for name in SCHEDULE_FIELDS:
            if getattr(self, name).shape != shape:
                raise ValueError(f"schedule {name} has shape {getattr(self, name).shape}, expected {shape}")
        for name, series in [("sky_deficit", self.sky_deficit)] + [
                (name, getattr(self, name)) for name in WIND_FIELDS if getattr(self, name) is not None] + [
                (f"ventilation[{v.zone}]", v.conductance) for v in self.ventilation]:
            if series.shape != shape[:1]:
                raise ValueError(f"{name} has shape {series.shape}, expected {shape[:1]}")

    @property
    def n_hours(self) -> int:
        """Number of hourly rows (the series repeats after them)."""
        return self.convective.shape[0]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-compatible dict (arrays compressed, see `encode_array`)."""
        return {"zones": list(self.zones), "sky_deficit": encode_array(self.sky_deficit),
                "ventilation": [v.to_dict() for v in self.ventilation],
                **{k: encode_array(getattr(self, k)) for k in WIND_FIELDS if getattr(self, k) is not None},
                **{k: encode_array(getattr(self, k)) for k in SCHEDULE_FIELDS}}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Schedules":
        """Schedules from `to_dict` output."""
        return cls(zones=tuple(data["zones"]), sky_deficit=decode_array(data["sky_deficit"]),
                   ventilation=tuple(Ventilation.from_dict(v) for v in data.get("ventilation", [])),
                   **{k: decode_array(data[k]) for k in WIND_FIELDS if k in data},
                   **{k: decode_array(data[k]) for k in SCHEDULE_FIELDS})

    def infiltration_mean(self) -> dict[str, float]:
        """Yearly mean infiltration conductance by zone in W/K."""
        return {z: float(v) for z, v in zip(self.zones, self.infiltration.mean(axis=0))}


@dataclass(frozen=True, eq=False)
class SolarGeometry:
    """Hourly solar geometry of the orientation groups, row k for the hour [k, k+1) h (local standard time).

    opaque: keys (azimuth, tilt, shading: `envelope.opaque_group`), beam (n_h, groups) = hour-mean cos+ of the
    incidence angle (and a shading group's sunlit fraction), sky (n_h, groups) =
    the hour's plane-of-array sky diffuse per W/m2 of DHI (Perez's anisotropic sky, bear_fmu.solar), ground
    (groups,) = the isotropic view factor times the ground reflectance. windows: keys (azimuth, tilt, panes,
    shading, glass, part, simple: `envelope.window_group`), beam weighted by the angular transmittance (the absorbed
    part: absorptance) (and a shading group's sunlit fraction), sky and ground by its hemispherical means.
    """

    opaque_keys: tuple[OpaqueKey, ...]
    opaque_beam: np.ndarray
    opaque_sky: np.ndarray
    opaque_ground: np.ndarray
    window_keys: tuple[WindowKey, ...]
    window_beam: np.ndarray
    window_sky: np.ndarray
    window_ground: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        """A JSON-compatible dict."""
        return {
            "opaque_keys": [list(k) for k in self.opaque_keys], "opaque_beam": encode_array(self.opaque_beam),
            "opaque_sky": encode_array(self.opaque_sky), "opaque_ground": self.opaque_ground.tolist(),
            "window_keys": [[*k[:4], [list(p) for p in k[4]], k[5], list(k[6])] for k in self.window_keys],
            "window_beam": encode_array(self.window_beam),
            "window_sky": encode_array(self.window_sky), "window_ground": self.window_ground.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "SolarGeometry":
        """Geometry from `to_dict` output."""
        widths = {"opaque": len(data["opaque_keys"]), "window": len(data["window_keys"])}
        tables = {f"{kind}_{part}": decode_array(data[f"{kind}_{part}"]) for kind in widths for part in ("beam", "sky")}
        # the hours from a kind that has groups: a building without windows (or without sunlit opaque faces) has
        # an empty table of the other kind, whose width says nothing of its length
        hours = next((tables[f"{kind}_beam"].size // width for kind, width in widths.items() if width), 0)
        shaped = {name: table.reshape(hours, widths[name.split("_")[0]]) for name, table in tables.items()}
        return cls(
            opaque_keys=tuple(opaque_key(k) for k in data["opaque_keys"]),
            opaque_ground=np.asarray(data["opaque_ground"], dtype=float),
            window_keys=tuple(window_key(k) for k in data["window_keys"]),
            window_ground=np.asarray(data["window_ground"], dtype=float),
            **shaped,
        )


def _hour(t: float | np.ndarray, n: int) -> tuple:
    """The row k of an n-hour series repeating over the years that holds t s, and the share of hour k gone."""
    if np.ndim(t) == 0:  # one copy: Python floats cost a fraction of numpy scalars
        h = float(t) / HOUR_S % n
        k = int(h)
        return k % n, h - k
    h = np.asarray(t, dtype=float) / HOUR_S % n
    k = h.astype(int)
    return k % n, h - k


def _reorder(keys_have: tuple, keys_want: tuple, what: str) -> np.ndarray:
    """Column indices taking `keys_have` order to `keys_want` order (every wanted key must be present)."""
    have = {tuple(k): i for i, k in enumerate(keys_have)}
    missing = [k for k in keys_want if tuple(k) not in have]
    if missing:
        raise ValueError(f"the solar geometry lacks the {what} orientation groups {missing}")
    return np.array([have[tuple(k)] for k in keys_want], dtype=int)



def envelope_layout(model: EnvelopeModel, n_zones: int) -> StepLayout:
    """The step vector's layout of an envelope model of n_zones zones."""
    return StepLayout(n_states=model.ss.n_states, n_zones=n_zones, opaque_groups=len(model.opaque_groups),
                      window_groups=len(model.window_groups), n_films=len(model.films.node),
                      n_links=len(model.radiant.face), envelope=True)


class EnvelopeGains:
    """Assembles the heat per state node (W) of an envelope model for a step, of one copy or a batch.

    It works on the step vector z of `stepvector.StepLayout` (`layout`): `fill` writes the sources, the airflow
    term added at the air nodes and the films' corrections from the state, weather and air heat already in z;
    `heat_map` takes z's heat blocks (`layout.tail`) to the heat per state, so one matrix takes z to the next
    state without a vector per node in between.
    """

    def __init__(self, model: EnvelopeModel, zone_names: list[str], schedules: Schedules | None,
                 solar: SolarGeometry | None):
        m, n = len(zone_names), model.ss.n_states
        self.m, self.n = m, n
        self.layout = lay = envelope_layout(model, m)
        self.schedules = schedules
        self.solar = solar
        og, wg = len(model.opaque_groups), len(model.window_groups)
        s = model.solar
        films, links = model.films, model.radiant
        n_c, n_r = len(films.node), len(links.face)
        n_f = n_c + n_r
        n_all = len(model.net.full_capacity)
        # A film's heat enters its face and, inside, leaves the zone's air node; a long-wave link's leaves the
        # zone's radiant star: one column each, the convective films first.
        film_map = np.zeros((n_all, n_f))
        film_map[films.node, np.arange(n_c)] = 1.0
        inside = films.air >= 0
        air_nodes = [model.net.node_index[f"air[{zone_names[i]}]"] for i in films.air[inside]]
        film_map[air_nodes, np.flatnonzero(inside)] = -1.0
        film_map[links.face, n_c + np.arange(n_r)] = 1.0
        film_map[links.star, n_c + np.arange(n_r)] = -1.0
        # Source layout: [convective M | radiant M | short-wave M | opaque og | window beam wg | window diffuse wg |
        # sky deficit (W/m2)], then the film heat; W_full (full network nodes) and `sources` take them in that order.
        base = np.hstack([model.zones.convective, model.zones.radiant, model.zones.shortwave, s.opaque,
                          s.window_beam, s.window_diffuse, s.sky_loss[:, None]])
        self.W_full = np.hstack([base, film_map])
        n_b = base.shape[1]
        if n_b != lay.sources.stop - lay.sources.start:
            raise ValueError(f"the envelope's {n_b} source columns do not fit the step layout's {lay.sources}")
        self.src = lay.sources  # in z
        self.air = lay.slice("air")
        self._film = lay.slice("films")
        self._radiant = lay.slice("links")
        self.size = lay.size
        self.film_columns = slice(n_b, n_b + n_f)  # of the `sources` vector
        w = model.net.inject @ self.W_full  # per state
        self.heat_map = np.hstack([w[:, :n_b], np.eye(n, m), w[:, n_b:]])  # z's tail -> heat per state (W)
        self._heat_T = np.ascontiguousarray(self.heat_map.T)
        self._sun = lay.slice("sun")
        self._internal = slice(lay.index("convective"), lay.index("sun"))
        self._sky_at = lay.index("sky")
        self._w = lay.index("weather")
        self._has_sun = og + wg > 0
        self.f_rad = model.people_radiant_fraction
        self.g_mean = model.infiltration_mean
        self._f_conv = 1.0 - self.f_rad
        # The air nodes' balance: G_a T_0 = q_a - sum_j G_aj x_j (j not a) + b_out T_out + b_ground T_ground,
        # q_a the heat reaching the air node from z's sources, air heat and films: T_0 = z @ H.T.
        self.g_air = np.diag(model.net.G)[:m].copy()  # W/K
        rows = model.net.G[:m].copy()
        rows[np.arange(m), np.arange(m)] = 0.0
        h = np.zeros((m, self.size))
        h[:, :n] = -rows
        h[:, self._w], h[:, self._w + 1] = model.net.b_out[:m], model.net.b_ground[:m]
        h[:, lay.tail] = self.heat_map[:m]
        self._H_T = np.ascontiguousarray((h / self.g_air[:, None]).T)
        self._init_films(model, films)
        if schedules is not None:
            cols = _reorder(tuple((z.casefold(),) for z in schedules.zones),
                            tuple((z.casefold(),) for z in zone_names), "schedule zone")
            pick = {k: np.ascontiguousarray(getattr(schedules, k)[:, cols]) for k in SCHEDULE_FIELDS}
            self._gains_h = np.hstack([pick["convective"], pick["radiant"], pick["shortwave"]])
            self._occupants, self._activity = pick["occupants"], pick["activity"]
            self._occupied = self._occupants.any(axis=1)
            # People's heat a0 + a1 T + a2 T^2 per zone and hour, clipped to [0, activity] (people_heat).
            self._people_poly = np.ascontiguousarray(np.stack(sensible_heat_in_t(self._activity), axis=1))
            self._dg = pick["infiltration"] - self.g_mean  # W/K beyond the state matrix's mean
            self._n_hours = schedules.n_hours
            self._sky = schedules.sky_deficit
            index = {z.casefold(): i for i, z in enumerate(zone_names)}
            vents = schedules.ventilation
            self._vents = bool(vents)
            # All ventilation objects at once: their zones, limits (one row per limit) and hourly conductances,
            # and the map adding each object's flow to its zone's.
            self._vent_zone = np.array([index[v.zone.casefold()] for v in vents], dtype=int)
            self._vent_limits = [np.array([getattr(v, k) for v in vents]) for k in LIMITS]
            self._vent_g = np.stack([v.conductance for v in vents], axis=1) if vents else None
            stacks = [v.stack for v in vents if v.stack is not None]
            self._vent_stack = None if not stacks else np.stack(
                [np.zeros(schedules.n_hours) if v.stack is None else v.stack for v in vents], axis=1)
            self._vent_discharge = np.array([np.nan if v.discharge is None else v.discharge for v in vents])
            self._vent_map = np.zeros((len(vents), m))
            self._vent_map[np.arange(len(vents)), self._vent_zone] = 1.0
        if solar is not None:
            io = _reorder(solar.opaque_keys, model.opaque_groups, "opaque")
            iw = _reorder(solar.window_keys, model.window_groups, "window")
            beam = np.hstack([solar.opaque_beam[:, io], solar.window_beam[:, iw], np.zeros((solar.opaque_beam.shape[0],
                                                                                           wg))])
            sky = np.hstack([solar.opaque_sky[:, io], np.zeros((beam.shape[0], wg)), solar.window_sky[:, iw]])
            ground = np.concatenate([solar.opaque_ground[io], np.zeros(wg), solar.window_ground[iw]])
            # Per hour i, the rows that (DNI, DNI f, DHI, GHI) weight: the beam factors at i, their change to
            # the next hour (linear in time within the hour), the hour's sky factors and the ground view factors.
            self._sun_h = np.ascontiguousarray(np.stack(
                [beam, np.roll(beam, -1, axis=0) - beam, sky, np.broadcast_to(ground, beam.shape)], axis=1))
            self._solar_hours = beam.shape[0]
        # Schedules and sun positions on the same hours: one hour index serves both.
        self._shared_hours = (self._has_sun and solar is not None and schedules is not None
                              and self._solar_hours == self._n_hours)

    def _init_films(self, model: EnvelopeModel, films: FilmMaps) -> None:
        """The faces' and radiant stars' temperatures from z (massless nodes, Kron), and what the films' and
        long-wave links' corrections need."""
        net, n = model.net, self.n
        links = model.radiant
        massless = net.full_capacity == 0
        states = ~massless
        where = np.full(len(massless), -1)
        where[massless] = np.arange(int(massless.sum()))
        stars = np.unique(links.star)  # one per zone, in zone order (they were made so)
        pick = np.eye(int(massless.sum()))[:, where[np.concatenate([films.node, stars])]]
        rows = np.linalg.solve(net.full_G[np.ix_(massless, massless)], pick).T  # G_mm symmetric
        # T_face = rows (B_m T_b + q_m - G_ms x): q_m the sources' heat at the massless nodes (not the films'),
        # from z's part up to the sources.
        self._prefix = self.src.stop
        h = np.zeros((pick.shape[1], self._prefix))
        h[:, :n] = -rows @ net.full_G[np.ix_(massless, states)]
        h[:, self._w:self._w + 2] = rows @ net.full_b[massless]
        h[:, self.src] = rows @ self.W_full[massless][:, :self.film_columns.start]
        # A face sees the states of its own part of the building only: a few per cent of h is not zero (below
        # round-off dropped), so in a large building the product is sparse; in a small one a dense product
        # costs less than the sparse call.
        h[np.abs(h) < 1e-15 * np.abs(h).max(axis=1, keepdims=True)] = 0.0
        self._face_rows = sparse.csr_matrix(h) if h.size > SPARSE_FACES else h
        self._films_air = films.air[films.air >= 0]
        self.film_owner = films.air  # each film's zone (-1: outside faces)
        self._film_area, self._film_nominal, self._film_up = films.area, films.nominal, films.up
        self._film_g = np.diag(net.full_G)[films.node]  # W/K: each face's own conductance
        self._walton = walton(films.up)
        n_in = int(np.count_nonzero(films.air >= 0))  # FilmMaps holds the inside faces first
        # Long-wave links: one per inside face, in FilmMaps's order; their zones' stars follow the faces among
        # the temperatures above.
        if not (np.array_equal(links.face, films.node[:n_in]) and np.array_equal(links.zone, films.air[:n_in])):
            raise ValueError("the long-wave links must be the inside faces, in their order")
        self._link_area, self._link_eps = links.area, SIGMA * links.emissivity
        self._link_hr = 4.0 * self._link_eps * T_MEAN_K ** 3
        self._star_g = np.diag(net.full_G)[stars]
        self._inside, self._outside = slice(0, n_in), slice(n_in, len(films.node))
        self._n_films = len(films.node)
        self._film_zone = np.zeros((n_in, self.m))  # inside face -> its zone
        self._film_zone[np.arange(n_in), films.air[:n_in]] = 1.0
        self._forced = None
        if n_in < len(films.node):
            s = self.schedules
            if s is None or s.wind_speed is None or s.wind_direction is None:
                raise ValueError("exterior films with forced convection need the schedules' wind_speed and "
                                 "wind_direction")
            o = self._outside
            self._film_eps = SIGMA * films.emissivity[o]
            self._film_hr = 4.0 * self._film_eps * T_MEAN_K ** 3
            w_f = windward_factor(s.wind_direction[:, None], films.azimuth[None, o], films.up[None, o])
            self._forced = w_f * films.forced[None, o] * np.sqrt(np.maximum(s.wind_speed, 0.0))[:, None]

    def _film_heat(self, z: np.ndarray, k: int | np.ndarray | None, airflow: np.ndarray | float = 0.0) -> None:
        """Write each face's film correction into z (W into the face): the hour's TARP coefficient (natural
        convection at the face's own temperature difference, forced at the hour's wind outside) less the state
        matrix's, a conductance change dg across the film, taken quasi-steady.

        Each face f at the temperature T_f the network gives it, of own conductance G_f, takes
        s = dg / (1 + dg / G_f). Outside: s (T_out - T_f). Inside, the coefficient is TARP's at the difference
        from the zone's air as the state has it, and the zone's faces and its air settle together: the air
        settles within minutes, so from the temperature T_0 its own balance gives it this step (neighbours,
        heat, the hour's airflow `airflow` W/K beyond the matrix's, before any film's correction), T_a = (G_a T_0
        + airflow T_out + sum s+ T_f) / (G_a + airflow + sum s+), s+ = max(s, 0) (only the films that add
        conductance settle), and face f takes s (T_a - T_f) from the air, which loses as much. Settling from the
        state's air instead, which already holds the last step's corrections, would count them twice: the air
        would couple to its faces by less than TARP's coefficient, the more so the larger the difference.
        """
        t_nodes = (self._face_rows @ z[..., :self._prefix].T).T
        self._radiant_heat(z, t_nodes)
        t_face = t_nodes[..., :self._n_films]
        o, i = self._outside, self._inside
        t_out = _column(z[..., self._w])
        t_across = np.empty_like(t_face)
        t_across[..., o] = t_out
        t_across[..., i] = z[..., :self.m][..., self._films_air]
        h = natural_convection(t_face - t_across, self._film_up, self._walton)
        if self._forced is not None:
            t_k, a_k = t_face[..., o] + KELVIN, t_across[..., o] + KELVIN
            # Forced convection, and long-wave to the air's temperature at the face's own: eps sigma
            # (T_s^2 + T_a^2)(T_s + T_a) instead of the matrix's 4 eps sigma T^3 at 20 C.
            h[..., o] += self._forced[k] + self._film_eps * (t_k * t_k + a_k * a_k) * (t_k + a_k) - self._film_hr
        dg = self._film_area * (h - self._film_nominal)
        s = dg * self._film_g / (self._film_g + dg)  # dg / (1 + dg / G_f) in one division
        if self._film_zone.size:
            # Only the faces whose film conducts more than the matrix's settle with the air: a settle that took
            # conductance away too would amplify the step's start (1 / (G_a + sum s) with sum s near -G_a where
            # the films hardly convect) into an oscillation from step to step; those corrections stay explicit.
            z[..., self._film] = 0.0
            t_0 = z @ self._H_T
            s_in = np.maximum(s[..., i], 0.0)
            total = s_in @ self._film_zone + airflow
            t_air = ((self.g_air * t_0 + airflow * t_out + (s_in * t_face[..., i]) @ self._film_zone)
                     / (self.g_air + total))
            t_across[..., i] = t_air[..., self._films_air]
        z[..., self._film] = s * (t_across - t_face)

    def _radiant_heat(self, z: np.ndarray, t_nodes: np.ndarray) -> None:
        """Write each inside long-wave link's correction into z (W into its face, out of the zone's star): eps sigma
        (T_f^2 + T_*^2)(T_f + T_*) at the face's and star's temperatures less the matrix's 4 eps sigma T^3 at
        20 C, quasi-steady as the inside films (a zone's faces and star settle together)."""
        i = self._inside
        t_f = t_nodes[..., i]
        star0 = t_nodes[..., self._n_films:]
        # Beyond a building's range (a controller's extreme commands can drive the model there) the coefficient
        # is held at the range's bound: the correction then stays well inside the coupling the matrix holds.
        f_k = np.clip(t_f, *RADIANT_RANGE) + KELVIN
        s_k = np.clip(star0[..., self._films_air], *RADIANT_RANGE) + KELVIN
        dg = self._link_area * (self._link_eps * (f_k * f_k + s_k * s_k) * (f_k + s_k) - self._link_hr)
        g = self._film_g[i]
        s = dg * g / (g + dg)
        star = (self._star_g * star0 + (s * t_f) @ self._film_zone) / (self._star_g + s @ self._film_zone)
        z[..., self._radiant] = s * (star[..., self._films_air] - t_f)

    def step_vector(self, x: np.ndarray, t_out: float | np.ndarray, t_ground: float | np.ndarray,
                    ghi: float | np.ndarray, q_air: np.ndarray | None = None) -> np.ndarray:
        """A new step vector z (see the class) holding the state (degC), the weather and the heat per air node
        (W); zeros elsewhere."""
        z = np.zeros(np.shape(x)[:-1] + (self.size,))
        w = self._w
        z[..., :self.n] = x
        z[..., w], z[..., w + 1], z[..., w + 2] = t_out, t_ground, ghi
        if q_air is not None:
            z[..., self.air] = np.asarray(q_air, dtype=float)[..., :self.m]
        return z

    def fill(self, z: np.ndarray, t: float | np.ndarray, dni: float | np.ndarray, dhi: float | np.ndarray,
             internal_gains: bool = True, people: bool = True, later: float = 0.0) -> None:
        """Write the sources, the films' corrections and the airflow term (added to the air nodes' heat) into z,
        whose state, weather and air heat are set, for the step starting at t s; batched z (N, size) with t and
        the irradiance scalars or (N,). later (s): the sun's positions that much after t, the schedules still
        t's hour's (a first-order hold's end within t's hour)."""
        m, w = self.m, self._w
        air = z[..., self.air]
        if self._has_sun:
            ghi = z[..., w + 2]
            if self.solar is None:
                if np.any(dni) or np.any(dhi) or np.any(ghi):
                    raise ValueError("this building has sunlit surfaces but no solar geometry "
                                     "(BuildingSpec.extra['solar']); it cannot take irradiance")
            else:
                i, f = hour = _hour(t, self._solar_hours)
                f = f + later / HOUR_S
                weights = np.empty(z.shape[:-1] + (1, 4))
                weights[..., 0, 0] = dni
                weights[..., 0, 1] = dni * f
                weights[..., 0, 2] = dhi
                weights[..., 0, 3] = ghi
                np.matmul(weights, self._sun_h[i], out=z[..., None, self._sun])
        if self.schedules is None:
            self._film_heat(z, None)
            return
        k = hour[0] if self._shared_hours else _hour(t, self._n_hours)[0]
        t_air, t_out = z[..., :m], z[..., w]
        src = z[..., self.src]
        if internal_gains:
            z[..., self._internal] = self._gains_h[k]
        else:
            z[..., self._internal] = 0.0
        if people and self._occupied[k].any():  # nights and weekends skip the polynomial
            sens = self._people_in_hour(k, t_air)
            src[..., :m] += self._f_conv * sens
            src[..., m:2 * m] += self.f_rad * sens
        z[..., self._sky_at] = self._sky[k]
        if self._vents:
            t_vent = t_air[..., self._vent_zone]
            runs = _runs(t_vent, _column(t_out), *self._vent_limits)
            g = self._vent_g[k]
            if self._vent_stack is not None:  # openings: the stack effect at the step's temperatures
                dt = np.abs(t_vent - _column(t_out))
                c_d = np.where(np.isnan(self._vent_discharge), 0.40 + 0.0045 * dt, self._vent_discharge)
                g = np.hypot(g, c_d * self._vent_stack[k] * np.sqrt(dt / (t_vent + KELVIN)))
            dg = self._dg[k] + (runs * g) @ self._vent_map
        else:
            dg = self._dg[k]
        self._film_heat(z, k, dg)
        share = dg * self.g_air / (self.g_air + dg)
        # The air nodes' own balance without the extra airflow gives T_0 (see the module docstring).
        t0 = z @ self._H_T
        np.subtract(_column(t_out), t0, out=t0)
        t0 *= share
        air += t0

    def _people_in_hour(self, k: int | np.ndarray, t_air: np.ndarray) -> np.ndarray:
        """Occupants' sensible heat per zone (W) in hour k at zone air t_air (degC)."""
        poly = self._people_poly[k]
        sens = poly[..., 2, :] * t_air
        sens += poly[..., 1, :]
        sens *= t_air
        sens += poly[..., 0, :]
        np.maximum(sens, 0.0, out=sens)
        np.minimum(sens, self._activity[k], out=sens)
        sens *= self._occupants[k]
        return sens

    def people_heat(self, t: float | np.ndarray, t_air: np.ndarray) -> np.ndarray:
        """The scheduled occupants' sensible heat per zone in W at t s (one value or per copy) and zone air
        t_air (degC): people x EnergyPlus's polynomial, clipped to [0, activity] W/person."""
        return self._people_in_hour(_hour(t, self._n_hours)[0], t_air)

    def people_peak(self) -> np.ndarray:
        """The largest scheduled occupants' heat per zone over the year (W): people x activity."""
        return (self._occupants * self._activity).max(axis=0)

    def sources(self, t: float | np.ndarray, x: np.ndarray, t_out: float | np.ndarray, t_ground: float | np.ndarray,
                ghi: float | np.ndarray, dni: float | np.ndarray, dhi: float | np.ndarray,
                q_air: np.ndarray | None = None, internal_gains: bool = True, people: bool = True
                ) -> tuple[np.ndarray, np.ndarray]:
        """The source vector of state x (n,) at t, and the heat added at the zone air nodes beside it (q_air
        and the airflow term, W per zone); W_full @ the source vector is the heat per full-network node (layout
        in __init__). Batched: x (N, n), t and the weather scalars or (N,), q_air (N, zones) give (N, ...)."""
        z = self.step_vector(x, t_out, t_ground, ghi, q_air)
        self.fill(z, t, dni, dhi, internal_gains, people)
        return np.concatenate([z[..., self.src], z[..., self._film.start:self._radiant.stop]], axis=-1), z[..., self.air]

    def node_heat(self, t: float, x: np.ndarray, t_out: float, t_ground: float, ghi: float, dni: float,
                  dhi: float, q_air: np.ndarray | None = None, internal_gains: bool = True, people: bool = True,
                  out: np.ndarray | None = None, later: float = 0.0) -> np.ndarray:
        """Heat per state node in W at t seconds since 1 January 00:00 from state x (degC) and the weather.

        q_air: extra heat per zone air node (W, e.g. HVAC). internal_gains: the scheduled lights and
        equipment; people: the scheduled occupants. Batched: x (N, n) with t and the weather scalars or (N,)
        and q_air (N, zones) give (N, n). later (s): at a first-order hold's end within t's hour (`fill`).
        """
        z = self.step_vector(x, t_out, t_ground, ghi, q_air)
        self.fill(z, t, dni, dhi, internal_gains, people, later)
        return np.matmul(z[..., self.layout.tail], self._heat_T, out=out)
