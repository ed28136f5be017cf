"""The default (paper) parameterisation, batch stepping and the data-driven variant."""

from __future__ import annotations

import numpy as np
import pytest

from bear_fmu.model import BuildingModel, BuildingSpec, ModelSettings, Zone
from bear_fmu.model.datadriven import Trajectory, fit
from bear_fmu.model.dynamics import simulate
from bear_fmu.model.occupancy import sensible_heat
from reference_cases import TUCSON_TZ, reference_spec
from state_space import NodeHeatStep

U = (6.0, 2.0, 0.5, 0.25, 2.0, 0.3, 2.6)


def _zone(name, x0, x1, y0, y1, z0, z1, wall=0.0, window=0.0):
    return Zone(name=name, z_centroid=(z0 + z1) / 2, xmin=x0, xmax=x1, ymin=y0, ymax=y1, zmin=z0, zmax=z1,
                floor_area=(x1 - x0) * (y1 - y0), exterior_net_wall_area=wall, exterior_window_area=window)


def _two_storey() -> BuildingSpec:
    """Two 10 x 10 m rooms side by side on the ground floor, one 20 x 10 m room over both."""
    return BuildingSpec("two-storey", (
        _zone("A", 0, 10, 0, 10, 0, 3, wall=90.0, window=10.0),
        _zone("B", 10, 20, 0, 10, 0, 3, wall=90.0),
        _zone("UP", 0, 20, 0, 10, 3, 6, wall=180.0, window=20.0),
    ), U)


def test_default_conductances_follow_the_geometry():
    net = BuildingModel(_two_storey(), ModelSettings(ground_weight=0.5)).network
    a, b, up = (net.zone_names.index(n) for n in ("A", "B", "UP"))
    intwall, floor, outwall, roof, ceiling, groundfloor, window = U
    assert net.K[a, b] == pytest.approx(3 * 10 * intwall)
    assert net.K[a, up] == pytest.approx(100 * floor * ceiling / (floor + ceiling))
    np.testing.assert_array_equal(net.K, net.K.T)
    # A roof only on the upper zone; ground only under the lower ones.
    assert net.k_out[a] == pytest.approx(90 * outwall + 10 * window)
    assert net.k_out[up] == pytest.approx(180 * outwall + 20 * window + 200 * roof)
    assert net.g[a] == pytest.approx(100 * groundfloor * 0.5) and net.g[up] == 0


def test_default_and_classic_differ_only_where_documented(bear_reference):
    spec = reference_spec(bear_reference["OfficeMedium_HotDry_Tucson_default"])
    classic = BuildingModel(spec, ModelSettings(physics="classic"), TUCSON_TZ).network
    default = BuildingModel(spec, ModelSettings(), TUCSON_TZ).network
    np.testing.assert_allclose(default.K, classic.K)  # rectangular zones: the same neighbours
    roofed = [n for n, k_d, k_c in zip(default.zone_names, default.k_out, classic.k_out) if k_d != k_c]
    # Classic puts a roof on the last zone of every layer (a perimeter zone and two lower plenums).
    assert "TOPFLOOR_PLENUM" not in roofed and "FIRSTFLOOR_PLENUM" in roofed


def test_steady_state_balances_heat():
    """At steady state the heat put in equals the heat lost to outdoors and ground."""
    model = BuildingModel(_two_storey(), ModelSettings(full_occ=(2.0, 0.0, 1.0)))
    stepper = model.stepper(86400.0 * 30)
    q = np.array([500.0, 0.0, 200.0])
    x = np.full(3, 20.0)
    for _ in range(20):
        x = stepper.step(0.0, x, 5.0, 10.0, 0.0, q_air=q, activity=120.0)
    net = model.network
    occ = model.occupant_heat(x, 120.0)
    assert occ == pytest.approx(np.array([2.0, 0.0, 1.0]) * sensible_heat(120.0, x.mean()))
    loss = net.k_out @ (x - 5.0) + net.g @ (x - 10.0)
    assert loss == pytest.approx(q.sum() + occ.sum(), rel=1e-9)


def test_occupants_input_equals_nominal_occupancy():
    model = BuildingModel(_two_storey(), ModelSettings(full_occ=(2.0, 1.0, 3.0)))
    st = model.stepper(900.0)
    x = np.array([21.0, 23.0, 26.0])
    nominal = st.step(0.0, x, 5.0, 10.0, 300.0, activity=130.0).copy()
    explicit = st.step(0.0, x, 5.0, 10.0, 300.0, activity=130.0, occupants=np.array([2.0, 1.0, 3.0]))
    np.testing.assert_allclose(explicit, nominal, rtol=0, atol=1e-12)
    # With no nominal occupancy the whole occupant heat is held over the step instead of its linear
    # part being integrated exactly: close to, not equal to, the nominal result.
    bare = BuildingModel(_two_storey(), ModelSettings()).stepper(900.0)
    np.testing.assert_allclose(bare.step(0.0, x, 5.0, 10.0, 300.0, activity=130.0,
                                         occupants=np.array([2.0, 1.0, 3.0])), nominal, atol=0.05)


def test_batch_equals_single_steps():
    model = BuildingModel(_two_storey(), ModelSettings(full_occ=(1.0, 2.0, 0.0)))
    rng = np.random.default_rng(1)
    n = 7
    X = rng.uniform(15, 30, (n, 3))
    t_out, ghi = rng.uniform(-10, 35, n), rng.uniform(0, 900, n)
    Q = rng.uniform(-3000, 3000, (n, 3))
    step = model.stepper(900.0)
    batch = step.step(0.0, X, t_out, 12.0, ghi, q_air=Q, activity=110.0).copy()
    reference = NodeHeatStep(model, 900.0)
    for i in range(n):
        np.testing.assert_allclose(batch[i], step.step(0.0, X[i], t_out[i], 12.0, ghi[i], q_air=Q[i], activity=110.0),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch[i], reference.step(X[i], t_out[i], 12.0, ghi[i], Q[i], 110.0),
                                   rtol=0, atol=1e-12)


def test_datadriven_fit_recovers_the_physics():
    """Fitted on a physics trajectory with varied inputs, the one-step test error is tiny."""
    model = BuildingModel(_two_storey(), ModelSettings())
    rng = np.random.default_rng(0)
    k = 2000
    hours = np.arange(k)
    t_out = 10 + 10 * np.sin(2 * np.pi * hours / 24)
    ghi = np.clip(800 * np.sin(2 * np.pi * (hours - 6) / 24), 0, None)
    t_ground = np.full(k, 12.0)
    q = rng.uniform(-2000, 2000, (k, 3))
    x = simulate(model, np.full(3, 20.0), t_out, t_ground, ghi, q, activity=120.0)
    fitted = fit(Trajectory(x, t_out, t_ground, ghi, q, np.full(k, 120.0)), 3, 8000.0)
    assert fitted.test_rmse < 1e-3
    np.testing.assert_allclose(fitted.A_d, model.discrete().A_d, atol=1e-4)
    x1 = fitted.step(x[10], t_out[10], 12.0, ghi[10], q[10], 120.0)
    np.testing.assert_allclose(x1, x[11], atol=1e-3)
