"""The envelope physics' network: analytic step response, exact Kron reduction, energy conservation over a year."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.linalg import expm

from bear_fmu.model import BuildingModel, BuildingSpec, ModelSettings
from bear_fmu.model.envelope import (
    C_AIR, ENVELOPE_KEY, RHO_AIR, R_SE, Element, EnvelopeData, half_if_symmetric, inside_film, slabs,
)
from envelope_cases import HOURS, two_zone_spec, weather, zone
from state_space import NodeHeatStep

ENVELOPE = ModelSettings(physics="envelope")


def _one_zone(layers: tuple[tuple[float, float], ...], area: float = 40.0, volume: float = 300.0) -> BuildingSpec:
    """One zone whose only element is an exterior wall of the given layers."""
    data = EnvelopeData(zones=("Z",), volumes=(volume,),
                        elements=(Element("wall", "exterior", "Z", area, layers),))
    return BuildingSpec("one-zone", (zone("Z", 0.0, 0.0),), extra={ENVELOPE_KEY: data.to_dict()})


def test_slabs_split_layers_by_their_time_constant():
    chain = slabs(((0.5, 0.0), (0.0769, 302400.0), (0.1, 500.0)))
    # The concrete (R C = 6.5 h) becomes 2 slabs; the light layers add their resistance, no node.
    assert [c for _, c in chain] == [151200.0, 151200.0, 0.0]
    r = [r for r, _ in chain]
    assert r == pytest.approx([0.5 + 0.0769 / 4, 0.0769 / 2, 0.0769 / 4 + 0.1])
    assert sum(r) == pytest.approx(0.5 + 0.0769 + 0.1)


def test_half_of_a_symmetric_construction():
    assert half_if_symmetric(((0.1, 10.0), (0.2, 20.0), (0.1, 10.0))) == ((0.1, 10.0), (0.1, 10.0))
    assert half_if_symmetric(((1.25, 98000.0),)) == ((0.625, 49000.0),)
    asymmetric = ((4.0, 0.0), (0.08, 3e5))
    assert half_if_symmetric(asymmetric) == asymmetric


def test_one_zone_step_response_matches_the_analytic_solution():
    """Air node + one wall node: the 2x2 system solved by hand (eigenvalues, eigenvectors), no expm."""
    area, volume, r, c = 40.0, 300.0, 1.0, 5000.0  # one slab: R C = 5000 s < 7200 s
    model = BuildingModel(_one_zone(((r, c),), area, volume), ENVELOPE)
    assert model.n_states == 2
    h_c, _ = inside_film("wall", 0.9)  # the star node has one surface: no radiative path
    c_m, c_a = c * area, RHO_AIR * C_AIR * volume
    k_om = area / (R_SE + r / 2)
    k_ma = 1.0 / (r / (2 * area) + 1.0 / (h_c * area))
    # States in the model's order: air first, then the wall node.
    M = np.array([[-k_ma / c_a, k_ma / c_a], [k_ma / c_m, -(k_ma + k_om) / c_m]])
    np.testing.assert_allclose(model.ss.A, M, rtol=1e-12)
    np.testing.assert_allclose(model.ss.B[:, 0], [0.0, k_om / c_m], rtol=1e-12)

    (a, b), (cc, d) = M
    tr, det = a + d, a * d - b * cc
    lam = np.array([(tr + np.sqrt(tr * tr - 4 * det)) / 2, (tr - np.sqrt(tr * tr - 4 * det)) / 2])
    vecs = np.array([[b, b], lam - a])  # columns: eigenvectors (b, lambda - a)
    coef = np.linalg.solve(vecs, -np.ones(2))  # x(0) = 0, steady state = T_out = 1 everywhere

    dt, n = 600.0, 288
    stepper = NodeHeatStep(model, dt)
    x = np.zeros(2)
    for k in range(1, n + 1):
        x = stepper.step(x, 1.0, 0.0, 0.0)
        exact = 1.0 + vecs @ (coef * np.exp(lam * k * dt))
        np.testing.assert_allclose(x, exact, rtol=0, atol=1e-10)


def _schur(G: np.ndarray, keep: list[int]) -> np.ndarray:
    """The conductance matrix seen from the `keep` nodes, all others eliminated."""
    rest = [i for i in range(len(G)) if i not in keep]
    return G[np.ix_(keep, keep)] - G[np.ix_(keep, rest)] @ np.linalg.solve(G[np.ix_(rest, rest)], G[np.ix_(rest, keep)])


def test_kron_reduction_keeps_the_steady_state():
    """Eliminating the massless nodes changes nothing in steady state: same UA from the air to outdoors."""
    model = BuildingModel(_one_zone(((0.05, 20000.0), (3.0, 0.0), (0.08, 11000.0))), ENVELOPE)
    net = model.envelope.net
    full = np.zeros((len(net.full_G) + 1, len(net.full_G) + 1))  # the outdoors as a last node
    full[:-1, :-1] = net.full_G
    full[:-1, -1] = full[-1, :-1] = -net.full_b[:, 0]
    full[-1, -1] = net.full_b[:, 0].sum()
    ua_full = -_schur(full, [0, len(full) - 1])[0, 1]
    reduced = np.zeros((model.n_states + 1, model.n_states + 1))
    reduced[:-1, :-1] = net.G
    reduced[:-1, -1] = reduced[-1, :-1] = -net.b_out
    reduced[-1, -1] = net.b_out.sum()
    h_c, _ = inside_film("wall", 0.9)
    expected = 40.0 / (R_SE + 0.05 + 3.0 + 0.08 + 1.0 / h_c)
    assert ua_full == pytest.approx(expected, rel=1e-12)
    assert -_schur(reduced, [0, len(reduced) - 1])[0, 1] == pytest.approx(expected, rel=1e-12)


def test_spec_round_trip_gives_the_same_model():
    spec = two_zone_spec()
    again = BuildingSpec.from_dict(json.loads(json.dumps(spec.to_dict())))
    a, b = BuildingModel(spec, ENVELOPE), BuildingModel(again, ENVELOPE)
    np.testing.assert_array_equal(a.ss.A, b.ss.A)
    np.testing.assert_array_equal(a.ss.B, b.ss.B)
    assert a.zone_names == ["A", "B"]
    assert a.n_states > a.n_zones  # mass nodes after the air nodes


@pytest.mark.parametrize("physics", ["paper", "classic"])
def test_classic_and_paper_node_heat_is_the_air_heat(physics):
    spec = BuildingSpec("boxes", (zone("A", 0.0, 0.0), zone("B", 10.0, 0.0), zone("C", 20.0, 0.0)),
                        u_values=(6.0, 2.0, 0.5, 0.25, 2.0, 0.3, 2.6))
    model = BuildingModel(spec, ModelSettings(physics=physics), time_zone=-7.0)
    q = model.node_heat(0.0, np.zeros(model.n_states), 10.0, 12.0, 500.0, 300.0, 100.0, q_air=[5.0, 6.0])
    np.testing.assert_array_equal(q, [5.0, 6.0, 0.0])


def test_energy_is_conserved_over_a_year():
    """Sum over a year of every heat flow (gains, solar, sky, boundaries) = change in stored heat, to 1e-6."""
    rng = np.random.default_rng(3)
    model = BuildingModel(two_zone_spec(), ENVELOPE)
    net, gains = model.envelope.net, model.gains
    dt = 3600.0
    stepper = NodeHeatStep(model, dt)
    n, p = model.n_states, model.ss.n_inputs
    # The exact integral of x over a step: d/dt [x, u, s] = [A x + B u, 0, x].
    aug = np.zeros((2 * n + p, 2 * n + p))
    aug[:n, :n], aug[:n, n:n + p], aug[n + p:, :n] = model.ss.A, model.ss.B, np.eye(n)
    phi = expm(aug * dt)
    int_x, int_u = phi[n + p:, :n], phi[n + p:, n:n + p]
    s = net.full_capacity > 0
    m = ~s
    Gmm_inv = np.linalg.inv(net.full_G[np.ix_(m, m)])
    Gms, Bm = net.full_G[np.ix_(m, s)], net.full_b[m]
    b_state = net.full_b[s]

    x = np.full(n, 15.0)
    stored0 = net.c @ x
    injected = boundary = scale = 0.0
    for t, t_out, t_ground, ghi, dni, dhi in weather(rng):
        src, direct = gains.sources(t, x, t_out, t_ground, ghi, dni, dhi)
        q_full = gains.W_full @ src
        q_full[: model.n_zones] += direct
        q = net.inject @ q_full
        u = np.concatenate([[t_out, t_ground, ghi], q])
        xs = int_x @ x + int_u @ u  # integral of the states over the step
        tb = np.array([t_out, t_ground])
        tm = Gmm_inv @ (-Gms @ xs + Bm @ tb * dt + q_full[m] * dt)  # integral of the massless temperatures
        # Heat from the boundaries into every node: sum of g_ib (T_b dt - integral of T_i).
        flow = (b_state @ tb * dt - b_state.sum(axis=1) * xs).sum() + (Bm @ tb * dt - Bm.sum(axis=1) * tm).sum()
        injected += q_full.sum() * dt
        boundary += flow
        scale += np.abs(q_full).sum() * dt + abs(flow)
        x = stepper.step(x, t_out, t_ground, ghi, q)
    stored = net.c @ x - stored0
    assert abs(stored - (injected + boundary)) <= 1e-6 * scale
    assert HOURS == 8760
