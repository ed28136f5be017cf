"""Exact discretisation against analytic solutions, including a singular state matrix."""

from __future__ import annotations

import numpy as np
import pytest

from bear_fmu.model import BuildingModel, BuildingSpec, ModelSettings, StateSpace, Zone, zoh

U = (6.299, 3.839, 0.514, 0.228, 4.488, 0.319, 2.615)


def _box(name: str, x0: float, x1: float, wall: float = 0.0, window: float = 0.0, z0: float = 0.0,
         z1: float = 3.0) -> Zone:
    return Zone(name=name, z_centroid=(z0 + z1) / 2, xmin=x0, xmax=x1, ymin=0.0, ymax=10.0, zmin=z0, zmax=z1,
                floor_area=(x1 - x0) * 10.0, exterior_net_wall_area=wall, exterior_window_area=window)


def test_one_zone_step_response_is_analytic():
    """C dT/dt = UA (T_out - T) + Q: T(t) = T_inf + (T0 - T_inf) exp(-t UA / C)."""
    zone = _box("Z", 0, 10, wall=60.0, window=10.0)
    spec = BuildingSpec("one", (zone,), U)
    model = BuildingModel(spec, ModelSettings(ground_weight=0.0))
    c = 1000 * 1.225 * zone.box_volume
    ua = 60.0 * U[2] + 10.0 * U[6] + zone.xy_area * U[3]
    t_out, q, t0 = -5.0, 1500.0, 20.0
    t_inf = t_out + q / ua
    for dt in (60.0, 900.0, 3600.0, 86400.0):
        x = model.stepper(dt).step(0.0, np.array([t0]), t_out, 0.0, 0.0, q_air=np.array([q]), activity=120.0)
        expected = t_inf + (t0 - t_inf) * np.exp(-dt * ua / c)
        assert x[0] == pytest.approx(expected, rel=0, abs=1e-9)


def test_singular_a_is_handled():
    """An adiabatic zone (A = 0): T grows by Q dt / C exactly; BEAR's A^-1 form would fail."""
    ss = StateSpace(A=np.zeros((1, 1)), B=np.array([[0.0, 0.0, 0.0, 1.0 / 5e5]]), state_names=("T[Z]",),
                    input_names=("T_out", "T_ground", "ghi", "Q[Z]"), n_zones=1)
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.inv(ss.A)
    d = zoh(ss, 3600.0)
    assert d.A_d[0, 0] == 1.0
    assert d.B_d[0, 3] == pytest.approx(3600.0 / 5e5, rel=1e-12)


def test_two_adiabatic_zones_conserve_heat():
    """Two zones coupled only to each other: singular A, and the total heat is conserved exactly."""
    spec = BuildingSpec("pair", (_box("A", 0, 10), _box("B", 10, 20)), (6.0, 0, 0, 0, 0, 0, 0))
    model = BuildingModel(spec, ModelSettings(ground_weight=0.0))
    assert abs(np.linalg.det(model.ss.A)) < 1e-30
    c = model.network.c
    x0 = np.array([30.0, 10.0])
    x = model.stepper(3600.0).step(0.0, x0, 0.0, 0.0, 0.0, q_air=np.zeros(2), activity=0.0)
    assert c @ x == pytest.approx(c @ x0, rel=1e-12)
    k = model.network.K[0, 1]
    assert k == pytest.approx(3.0 * 10.0 * 6.0)  # shared wall 3 m x 10 m at 6 W/m2K
    # The difference decays with rate K (1/C_a + 1/C_b).
    assert x[0] - x[1] == pytest.approx((x0[0] - x0[1]) * np.exp(-3600.0 * k * (1 / c[0] + 1 / c[1])), abs=1e-9)


def test_discretisations_are_cached_per_step():
    spec = BuildingSpec("one", (_box("Z", 0, 10, wall=10.0),), U)
    model = BuildingModel(spec)
    assert model.discrete(900) is model.discrete(900.0)
    assert model.discrete(900) is not model.discrete(3600)


@pytest.mark.parametrize("dt", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_step_is_refused(dt):
    spec = BuildingSpec("one", (_box("Z", 0, 10, wall=10.0),), U)
    with pytest.raises(ValueError, match="dt"):
        BuildingModel(spec).discrete(dt)


def _envelope_model() -> BuildingModel:
    from envelope_cases import two_zone_spec

    return BuildingModel(two_zone_spec(), ModelSettings(physics="envelope"))


def _two_zone_model(physics: str = "paper") -> BuildingModel:
    spec = BuildingSpec("two", (_box("A", 0, 10, wall=40.0, window=8.0), _box("B", 10, 20, wall=30.0)), U)
    return BuildingModel(spec, ModelSettings(physics=physics), time_zone=-7.0)


def test_the_first_order_hold_is_the_ode_under_ramping_inputs():
    """x(dt) = A_d x + B_d u0 + B_ramp (u1 - u0) equals the continuous model integrated (scipy's solve_ivp, tight
    tolerances) with the inputs ramping linearly from u0 to u1, from the augmented exponential and the modes."""
    from scipy.integrate import solve_ivp

    from bear_fmu.model.discretize import ramp

    model = _two_zone_model()
    ss = model.ss
    x0 = np.array([18.0, 24.0])
    u0 = np.array([-5.0, 10.0, 100.0, 500.0, 0.0])
    u1 = np.array([3.0, 10.0, 700.0, -200.0, 900.0])
    for dt in (60.0, 3600.0, 86400.0):
        def rhs(t, x):
            return ss.A @ x + ss.B @ (u0 + (u1 - u0) * t / dt)

        want = solve_ivp(rhs, (0.0, dt), x0, method="LSODA", rtol=1e-12, atol=1e-12).y[:, -1]
        for d, b_ramp in ((zoh(ss, dt), ramp(ss, dt)), (zoh(ss, dt, model.modes), ramp(ss, dt, model.modes))):
            got = d.A_d @ x0 + d.B_d @ u0 + b_ramp @ (u1 - u0)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-8)


def test_the_ramp_factor_is_continuous_where_its_series_takes_over():
    """ramp_phi's series (|lambda dt| < 1e-2) and closed form meet: (e^x - 1 - x) / x^2 dt on both sides."""
    from bear_fmu.model.discretize import _SERIES, ramp_phi

    dt = 100.0
    lam = np.array([-_SERIES * (1 - 1e-9), -_SERIES * (1 + 1e-9), 0.0, 1e-9]) / dt
    got = ramp_phi(lam, dt)
    x = lam * dt
    exact = [dt * sum(xi ** k / np.prod(np.arange(1.0, k + 3)) for k in range(12)) for xi in x]
    np.testing.assert_allclose(got, exact, rtol=1e-14)


@pytest.mark.parametrize("physics", ["classic", "paper", "envelope"])
def test_the_modal_hold_equals_the_exponential(physics):
    """`BuildingModel.discrete` (from the modes where A has them) equals the augmented exponential to 1e-12 of
    its largest entry, at a step of seconds, an hour and a day; classic's nominal occupants make A unsymmetric
    (the general decomposition), the other two are symmetric networks."""
    model = _envelope_model() if physics == "envelope" else _two_zone_model(physics)
    assert model.modes is not None
    for dt in (7.0, 3600.0, 86400.0):
        got, want = model.discrete(dt), zoh(model.ss, dt)
        for a, b in ((got.A_d, want.A_d), (got.B_d, want.B_d)):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max())


@pytest.mark.parametrize("physics", ["classic", "envelope"])
def test_the_hold_s_integral_gives_the_exact_step(physics):
    """`hold_integral`'s Phi (the C step's held form x + Phi (A x + B u)): I + Phi A equals the augmented
    exponential's A_d to 1e-12 (the identity's scale) and Phi B its B_d to 1e-12 of its largest entry, from the
    modes and without them; a step with A = 0 is Phi = dt I."""
    from bear_fmu.model.discretize import hold_integral

    model = _envelope_model() if physics == "envelope" else _two_zone_model(physics)
    n = model.n_states
    for dt in (7.0, 900.0, 86400.0):
        want = zoh(model.ss, dt)
        for phi in (hold_integral(model.ss, dt, model.modes), hold_integral(model.ss, dt)):
            np.testing.assert_allclose(np.eye(n) + phi @ model.ss.A, want.A_d, rtol=0, atol=1e-12)
            np.testing.assert_allclose(phi @ model.ss.B, want.B_d, rtol=0, atol=1e-12 * np.abs(want.B_d).max())
    still = StateSpace(A=np.zeros((1, 1)), B=np.ones((1, 4)), state_names=("T[Z]",),
                       input_names=("T_out", "T_ground", "ghi", "Q[Z]"), n_zones=1)
    assert hold_integral(still, 900.0)[0, 0] == pytest.approx(900.0, rel=1e-15)


def test_a_modal_step_of_any_size_equals_the_exponential():
    """`BuildingModel.any_stepper` (modes, no matrix per size) steps as the expm step with the ramp, to 1e-12."""
    from bear_fmu.model.discretize import DiscreteStateSpace, ramp
    from bear_fmu.model.step import Step

    model = _two_zone_model()
    x = np.array([18.0, 24.0])
    for dt in (7.0, 900.0, 3599.5):
        d = zoh(model.ss, dt)
        expm_step = Step(model, DiscreteStateSpace(d.A_d, d.B_d, dt, ramp(model.ss, dt)))
        want = expm_step.step(0.0, x, 2.0, 10.0, 300.0, end=(6.0, 500.0, 0.0, 0.0))
        got = model.any_stepper(dt).step(0.0, x, 2.0, 10.0, 300.0, end=(6.0, 500.0, 0.0, 0.0))
        np.testing.assert_allclose(got, want, rtol=1e-12)


def test_hour_pieces_split_a_step_at_whole_hours():
    """Steps split where they cross whole hours, starts within 1e-6 s of an hour put on it."""
    from bear_fmu.model.boundary import hour_pieces

    assert hour_pieces(0.0, 3600.0) == [(0.0, 3600.0)]
    assert hour_pieces(100.0, 5400.0) == [(100.0, 3500.0), (3600.0, 1900.0)]
    assert hour_pieces(3590.0, 10.0) == [(3590.0, 10.0)]
    assert hour_pieces(3600.0 - 4e-10, 10.0)[0][0] == 3600.0
    pieces = hour_pieces(1800.0, 86400.0)
    assert len(pieces) == 25 and sum(p for _, p in pieces) == 86400.0
