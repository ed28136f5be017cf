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
