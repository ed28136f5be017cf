"""Heat per node of the envelope physics: where gains, occupants, airflows and solar land."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bear_fmu.model import BuildingModel, ModelSettings
from bear_fmu.energyplus.envelope import doe2_roughness, forced_convection
from bear_fmu.model.exterior import doe2_convection, doe2_film
from bear_fmu.model.envelope import (
    H_CONV_MIN, SCHEDULES_KEY, EnvelopeData, natural_convection, outside_film, window_absorptance, windward_factor,
)
from bear_fmu.model.gains import Schedules, Ventilation
from bear_fmu.model.grid import grid_building
from bear_fmu.model.occupancy import sensible_heat
from envelope_cases import HOURS, two_zone_envelope, two_zone_spec
from state_space import NodeHeatStep

ENVELOPE = ModelSettings(physics="envelope")


def _flat_schedules(**values: float) -> Schedules:
    """Constant schedules for zones A and B (zeros unless given), no ventilation, a 3 m/s south wind."""
    def series(name: str) -> np.ndarray:
        return np.full((HOURS, 2), values.get(name, 0.0))

    return Schedules(zones=("A", "B"), **{k: series(k) for k in (
        "convective", "radiant", "shortwave", "occupants", "activity", "infiltration")},
        sky_deficit=np.full(HOURS, values.get("sky_deficit", 0.0)), wind_speed=np.full(HOURS, 3.0),
        wind_direction=np.full(HOURS, 180.0))


def _model(schedules: Schedules | None = None) -> BuildingModel:
    spec = two_zone_spec()
    if schedules is not None:
        spec = dataclasses.replace(spec, extra={**spec.extra, SCHEDULES_KEY: schedules.to_dict()})
    return BuildingModel(spec, ENVELOPE)


def _full_heat(model: BuildingModel, x: np.ndarray, *args, **kwargs) -> np.ndarray:
    """Heat per node of the full network (W) for one step."""
    gains = model.gains
    src, direct = gains.sources(0.0, x, *args, **kwargs)
    src[gains.film_columns] = 0.0  # the films' own heat (tested below) aside
    q = gains.W_full @ src
    q[: model.n_zones] += direct
    return q


def _nodes(model: BuildingModel, suffix: str) -> list[int]:
    """Full-network nodes whose name ends with `suffix`."""
    return [i for name, i in model.envelope.net.node_index.items() if name.endswith(suffix)]


def test_convective_gains_land_on_the_air_node():
    model = _model(_flat_schedules(convective=100.0))
    x = np.full(model.n_states, 20.0)
    q = _full_heat(model, x, 20.0, 20.0, 0.0, 0.0, 0.0, people=False)
    np.testing.assert_allclose(q[:2], 100.0)
    np.testing.assert_allclose(q[2:], 0.0, atol=1e-12)
    # Without gains, at one temperature throughout, nothing flows: no gain, no film change, no airflow heat.
    q = model.node_heat(0.0, x, 20.0, 20.0, 0.0, 0.0, 0.0, internal_gains=False, people=False)
    np.testing.assert_allclose(q, 0.0, atol=1e-9)


def test_radiant_gains_spread_over_the_surfaces_by_area_and_emissivity():
    model = _model(_flat_schedules(radiant=100.0))
    q = _full_heat(model, np.full(model.n_states, 20.0), 20.0, 20.0, 0.0, 0.0, 0.0, people=False)
    data = two_zone_envelope()
    # Zone A's inside faces: its own elements, the window, and no others (B's faces belong to B).
    areas = {e.name: e.area for e in data.elements if e.zone == "A"} | {"A_window": 6.0}
    emissivity = {"A_window": 0.84}
    weights = {name: a * emissivity.get(name, 0.9) for name, a in areas.items()}
    for name, w in weights.items():
        (node,) = [i for n, i in model.envelope.net.node_index.items() if f":{name}:in[A]" in n]
        assert q[node] == pytest.approx(100.0 * w / sum(weights.values()))
    assert q.sum() == pytest.approx(200.0)
    assert q[:2] == pytest.approx([0.0, 0.0])


def test_occupants_give_energyplus_sensible_heat_split_radiant_and_convective():
    model = _model(_flat_schedules(occupants=10.0, activity=120.0))
    x = np.full(model.n_states, 20.0)
    x[:2] = [24.0, 30.0]
    q = _full_heat(model, x, 20.0, 20.0, 0.0, 0.0, 0.0)
    sens = 10.0 * sensible_heat(120.0, np.array([24.0, 30.0]))
    np.testing.assert_allclose(q[:2], 0.7 * sens)
    assert q.sum() == pytest.approx(sens.sum())
    hot = x.copy()
    hot[:2] = 60.0  # the polynomial turns negative: no heat, not a sink
    assert _full_heat(model, hot, 20.0, 20.0, 0.0, 0.0, 0.0).sum() == pytest.approx(0.0, abs=1e-9)


def test_a_large_airflow_pulls_the_air_to_outdoors_without_overshoot():
    """A fan of 1e6 W/K: the quasi-steady air node lands at (G_a T0 + dg T_out) / (G_a + dg), not beyond."""
    base = _flat_schedules()
    fan = dataclasses.replace(base, infiltration=np.tile([1e6, 0.0], (HOURS, 1)))
    model = _model(fan)
    x = np.full(model.n_states, 20.0)
    stepper = NodeHeatStep(model, 3600.0)
    for _ in range(3):
        q = model.node_heat(0.0, x, 0.0, 20.0, 0.0, 0.0, 0.0)
        x = stepper.step(x, 0.0, 20.0, 0.0, q)
        assert 0.0 <= x[0] < 0.05  # zone A follows the outdoor air
        assert x[1] > 5.0  # zone B, above it, does not


def test_sunlit_wall_absorbs_alpha_area_irradiance_at_its_outside_face():
    model = _model(_flat_schedules())
    x = np.full(model.n_states, 20.0)
    q = _full_heat(model, x, 20.0, 20.0, 0.0, 0.0, 200.0, people=False)  # diffuse only: 200 W/m2
    (wall_out,) = _nodes(model, "A_wall:out")
    # Synthetic geometry: sky factor 0.5 -> 100 W/m2 on the wall, 0.7 absorbed over 30 m2.
    assert q[wall_out] == pytest.approx(0.7 * 30.0 * 100.0)


def test_transmitted_beam_lands_on_the_floor():
    model = _model(_flat_schedules())
    x = np.full(model.n_states, 20.0)
    t_noon = 12 * 3600.0
    gains = model.gains
    src, _ = gains.sources(t_noon, x, 20.0, 20.0, 0.0, 800.0, 0.0, people=False)
    src[gains.film_columns] = 0.0
    q = gains.W_full @ src
    (floor_in,) = _nodes(model, "A_floor:in[A]")
    beam = 6.0 * 0.3 * 800.0 * 0.35  # W: window area x tau x DNI x the synthetic beam factor at noon
    # As EnergyPlus's FullExterior: the floor absorbs 0.7 of the beam and reflects the rest as diffuse light,
    # which zone A's faces absorb by area x absorptance (wall 30, floor 100, ceiling 100, mass 80 m2, all 0.7)
    # and its window by area x (absorptance + transmittance), the transmitted part lost outside.
    window = two_zone_envelope().windows[0]
    faces = 0.7 * (30.0 + 100.0 + 100.0 + 80.0) + 6.0 * (window_absorptance(window) + 0.3)
    assert q[floor_in] == pytest.approx(beam * (0.7 + 0.3 * 0.7 * 100.0 / faces))
    (ceiling_in,) = _nodes(model, "A_ceiling:in[A]")
    assert q[ceiling_in] == pytest.approx(beam * 0.3 * 0.7 * 100.0 / faces)  # the reflected part, diffuse


def test_schedules_round_trip():
    s = Schedules.from_dict(two_zone_spec().extra[SCHEDULES_KEY])
    again = Schedules.from_dict(s.to_dict())
    np.testing.assert_array_equal(s.infiltration, again.infiltration)
    assert again.ventilation[0].running(25.0, 10.0) and not again.ventilation[0].running(23.0, 10.0)
    assert EnvelopeData.from_dict(two_zone_envelope().to_dict()) == two_zone_envelope()


def test_batched_node_heat_equals_one_copy_at_a_time():
    model = _model()
    rng = np.random.default_rng(5)
    X = rng.uniform(15.0, 35.0, (4, model.n_states))
    t = np.array([0.0, 9.5 * 3600, 13 * 3600.0, 200 * 86400.0 + 3600])
    t_out, ghi, dni, dhi = rng.uniform(0, 30, 4), rng.uniform(0, 800, 4), rng.uniform(0, 800, 4), rng.uniform(0, 200, 4)
    q_air = rng.uniform(-1000, 1000, (4, 2))
    batch = model.gains.node_heat(t, X, t_out, 12.0, ghi, dni, dhi, q_air=q_air)
    for i in range(4):
        one = model.node_heat(t[i], X[i], t_out[i], 12.0, ghi[i], dni[i], dhi[i], q_air=q_air[i])
        np.testing.assert_allclose(batch[i], one, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("physics", ["envelope", "paper"])
def test_step_is_node_heat_then_state_space(physics):
    """The one step (sources straight into one matrix) is the state space driven by the node heat, with
    occupants and flags."""
    spec = two_zone_spec() if physics == "envelope" else grid_building(2)
    model = BuildingModel(spec, ModelSettings(physics=physics, full_occ=(1.0, 2.0)))
    stepper, reference = model.stepper(900.0), NodeHeatStep(model, 900.0)
    rng = np.random.default_rng(7)
    for t in (0.0, 9.25 * 3600, 13.5 * 3600, 180 * 86400.0 + 1800):
        x = rng.uniform(15.0, 35.0, model.n_states)  # zone B above and below its fan's 24 C limit
        q_air = rng.uniform(-2000.0, 2000.0, 2)
        occupants = rng.uniform(0.0, 5.0, 2)
        weather = (rng.uniform(-5, 35), 12.0, rng.uniform(0, 800), rng.uniform(0, 800), rng.uniform(0, 200))
        for flags in ((True, True), (False, True), (True, False)):
            q = model.node_heat(t, x, *weather, q_air=q_air, internal_gains=flags[0], people=flags[1])
            want = reference.step(x, *weather[:3], q, 110.0, occupants)
            got = stepper.step(t, x, *weather, q_air, 110.0, occupants, *flags)
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-10)


def test_natural_convection_is_waltons_and_ashraes_vertical():
    dt = np.array([8.0, 8.0, -8.0, 8.0, 0.0])
    up = np.array([0.0, 1.0, 1.0, -1.0, 1.0])  # upright; a warm roof; a cold roof; a warm ceiling; no difference
    want = [1.31 * 2.0, 9.482 * 2.0 / 6.238, 1.810 * 2.0 / 2.382, 1.810 * 2.0 / 2.382, H_CONV_MIN]
    np.testing.assert_allclose(natural_convection(dt, up), want, rtol=2e-3)  # 1.810 / 1.382 = 1.3097, not 1.31


def test_windward_factor_is_one_within_100_degrees_and_for_roofs():
    wind_from = np.array([180.0, 290.0, 0.0, 0.0])
    azimuth = np.array([180.0, 180.0, 180.0, 180.0])
    up = np.array([0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(windward_factor(wind_from, azimuth, up), [1.0, 0.5, 0.5, 1.0])


def test_forced_convection_from_the_surface_geometry_and_roughness():
    wall = [(0, 0, 3), (0, 0, 0), (10, 0, 0), (10, 0, 3)]  # 10 m x 3 m: A 30 m2, P 26 m
    model = {
        "SurfaceConvectionAlgorithm:Outside": {"SurfaceConvectionAlgorithm:Outside 1": {"algorithm": "TARP"}},
        "BuildingSurface:Detailed": {"Wall 1": {
            "outside_boundary_condition": "Outdoors", "construction_name": "Ext Wall",
            "vertices": [dict(zip(("vertex_x_coordinate", "vertex_y_coordinate", "vertex_z_coordinate"), v))
                         for v in wall]}},
        "FenestrationSurface:Detailed": {"Window 1": {
            "building_surface_name": "WALL 1", "construction_name": "Glazing",
            **{f"vertex_{i}_{c}_coordinate": v for i, p in enumerate(wall, 1) for c, v in zip("xyz", p)}}},
        "Construction": {"Ext Wall": {"outside_layer": "Stucco"}, "Glazing": {"outside_layer": "Simple Glass"}},
        "Material": {"Stucco": {"roughness": "Smooth"}},
        "WindowMaterial:SimpleGlazingSystem": {"Simple Glass": {}},
    }
    forced = forced_convection(model)
    assert forced["WALL 1"] == pytest.approx(2.537 * 1.11 * np.sqrt(26.0 / 30.0))
    assert forced["WINDOW 1"] == pytest.approx(2.537 * 1.0 * np.sqrt(26.0 / 30.0))  # glass: very smooth
    assert doe2_roughness(model) == {}
    del model["SurfaceConvectionAlgorithm:Outside"]  # EnergyPlus's default exterior algorithm is DOE-2's
    assert forced_convection(model) == {}
    assert doe2_roughness(model) == {"WALL 1": 1.11, "WINDOW 1": 1.0}


def test_doe2_films_by_hand():
    """DOE-2's exterior convection at 3 m/s on a medium-rough wall: h_n = 1.31 (TARP's upright face at 1 K);
    windward hypot(1.31, 3.26 * 3^0.89) = 8.766, leeward hypot(1.31, 3.55 * 3^0.617) = 7.119, their mean 7.943;
    1.31 + 1.52 (7.943 - 1.31) = 11.39 W/m2K, against ISO 6946's 4 + 4 v = 16."""
    assert doe2_convection(1.52, 3.0, 0.0) == pytest.approx(11.39, abs=0.01)
    assert doe2_convection(1.0, 0.0, 0.0) == pytest.approx(1.31, abs=1e-3)  # no wind: natural convection alone
    radiative = 4.0 * 0.9 * 5.670374419e-8 * 293.15 ** 3
    assert doe2_film(1.52, 3.0, 0.9, 0.0) == pytest.approx(1.0 / (11.39 + radiative), rel=1e-3)
    assert doe2_film(1.52, 3.0, 0.9, 0.0) > outside_film(3.0, 0.9)  # a weaker film than ISO 6946's


def test_an_inside_film_moves_heat_from_a_warm_face_to_the_air_quasi_steadily():
    """The film correction at each face: TARP's h at the face's own temperature difference less the matrix's,
    a conductance change dg taken quasi-steady (s = dg / (1 + dg / G_face)) with the zone's air settling among
    its faces (those whose s > 0) from its own balance T_0 this step; T_face the massless network's own solution."""
    model = _model(_flat_schedules())
    gains, net, films = model.gains, model.envelope.net, model.envelope.films
    rng = np.random.default_rng(3)
    x = rng.uniform(10.0, 30.0, model.n_states)
    src, _ = gains.sources(0.0, x, 5.0, 10.0, 0.0, 0.0, 0.0, people=False)
    heat, radiant = src[gains.film_columns][:len(films.node)], src[gains.film_columns][len(films.node):]
    # Independent: the massless nodes' temperatures from the full network with no film correction.
    massless = net.full_capacity == 0
    q = gains.W_full @ np.where(np.arange(src.size) >= gains.film_columns.start, 0.0, src)
    G = net.full_G
    t_m = np.linalg.solve(G[np.ix_(massless, massless)], q[massless] + net.full_b[massless] @ [5.0, 10.0]
                          - G[np.ix_(massless, ~massless)] @ x)
    t_all = np.zeros(len(massless))
    t_all[massless], t_all[~massless] = t_m, x
    inside = films.air >= 0
    t_face = t_all[films.node[inside]]
    zone = films.air[inside]
    g_air = np.diag(net.G)[:2]  # the air nodes' own conductances in the reduced network
    # TARP's coefficient at the face's difference from the state's air; the air settling from the temperature
    # the reduced network's balance gives it (neighbours, boundaries, heat reaching it but the films').
    dg = films.area[inside] * (natural_convection(t_face - x[:2][zone], films.up[inside]) - films.nominal[inside])
    s = dg / (1.0 + dg / np.diag(G)[films.node[inside]])
    no_films = src.copy()
    no_films[gains.film_columns.start:gains.film_columns.start + len(films.node)] = 0.0
    q_air = (net.inject @ (gains.W_full @ no_films))[:2]
    neighbours = net.G[:2] @ x - g_air * x[:2]
    t_air0 = (q_air - neighbours + net.b_out[:2] * 5.0 + net.b_ground[:2] * 10.0) / g_air
    settle = np.maximum(s, 0.0)  # only the films that add conductance settle with the air
    t_air = np.array([(g_air[j] * t_air0[j] + (settle * t_face)[zone == j].sum()) /
                      (g_air[j] + settle[zone == j].sum()) for j in range(2)])
    np.testing.assert_allclose(heat[inside], s * (t_air[zone] - t_face), rtol=1e-9, atol=1e-9)
    # The zone's settling faces and air settle together: the heat those faces take is what the air gives up.
    assert np.any(s < 0) and np.any(s > 0)  # both kinds of correction are exercised
    for j in range(2):
        assert heat[inside][(zone == j) & (s > 0)].sum() == pytest.approx(g_air[j] * (t_air0[j] - t_air[j]),
                                                                          rel=1e-9)
    # Outside: natural convection, the 3 m/s south wind's forced convection (every forced face here meets it)
    # and the long-wave exchange at the face's own temperature, each against the matrix's fixed film.
    out = ~inside
    t_o, t_k, a_k = t_all[films.node[out]], t_all[films.node[out]] + 273.15, 5.0 + 273.15
    eps = films.emissivity[out] * 5.670374419e-8
    h = (natural_convection(t_o - 5.0, films.up[out]) + films.forced[out] * np.sqrt(3.0)
         + eps * (t_k ** 2 + a_k ** 2) * (t_k + a_k) - 4 * eps * 293.15 ** 3)
    dg = films.area[out] * (h - films.nominal[out])
    s_o = dg / (1.0 + dg / np.diag(G)[films.node[out]])
    assert out.sum() == 3  # the south wall, its window and the roof
    np.testing.assert_allclose(heat[out], s_o * (5.0 - t_o), rtol=1e-9, atol=1e-9)
    # What a face gains its zone's air loses: inside films move heat, they make none.
    columns = gains.W_full[:, gains.film_columns]
    np.testing.assert_allclose(columns[:, :len(films.node)][:, inside].sum(axis=0), 0.0, atol=1e-12)
    # Inside long-wave: eps sigma (T_f^2 + T_*^2)(T_f + T_*) against 4 eps sigma (293.15 K)^3, each face with its
    # zone's radiant star, the star settling among its faces; what the faces take the star gives.
    links = model.envelope.radiant
    t_f, t_s0 = t_all[links.face], t_all[links.star]
    f_k, s_k = t_f + 273.15, t_s0 + 273.15
    eps = 5.670374419e-8 * links.emissivity
    dg = links.area * (eps * (f_k ** 2 + s_k ** 2) * (f_k + s_k) - 4 * eps * 293.15 ** 3)
    s_r = dg / (1.0 + dg / np.diag(G)[links.face])
    g_star = np.diag(G)[links.star]
    star = np.array([(g_star[links.zone == j][0] * t_s0[links.zone == j][0] + (s_r * t_f)[links.zone == j].sum())
                     / (g_star[links.zone == j][0] + s_r[links.zone == j].sum()) for j in range(2)])
    np.testing.assert_allclose(radiant, s_r * (star[links.zone] - t_f), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(columns[:, len(films.node):].sum(axis=0), 0.0, atol=1e-12)


def test_an_opening_adds_its_stack_effect_to_its_wind_flow():
    """EnergyPlus's WindandStackOpenArea: G = sqrt(G_w^2 + (C_D stack sqrt(|dT| / T_zone))^2), C_D = 0.40 +
    0.0045 |dT| when autocalculated; nothing outside the temperature limits."""
    def heat(*ventilation: Ventilation) -> np.ndarray:
        model = _model(dataclasses.replace(_flat_schedules(), ventilation=ventilation))
        x = np.full(model.n_states, 20.0)
        x[1] = 30.0  # zone B 20 K above the outdoor air
        return model.node_heat(0.0, x, 10.0, 20.0, 0.0, 0.0, 0.0, people=False)

    opening = Ventilation("B", np.full(HOURS, 50.0), max_indoor=40.0, stack=np.full(HOURS, 300.0))
    g = np.hypot(50.0, (0.40 + 0.0045 * 20.0) * 300.0 * np.sqrt(20.0 / 303.15))
    wind_only = Ventilation("B", np.full(HOURS, g), max_indoor=40.0)  # the same conductance, no stack
    np.testing.assert_allclose(heat(opening), heat(wind_only), rtol=1e-6)  # schedules are stored as float32
    assert not np.allclose(heat(opening), heat(Ventilation("B", np.full(HOURS, 50.0), max_indoor=40.0)))
    closed = dataclasses.replace(opening, max_indoor=25.0)  # B is too warm for it to open
    np.testing.assert_allclose(heat(closed), heat(), rtol=1e-12, atol=1e-9)
    assert not np.allclose(heat(opening), heat())
