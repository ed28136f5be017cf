"""BEAR-classic against the original BEAR's golden numbers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from bear_fmu.model import BuildingModel
from reference_cases import GOLDEN_CASES as CASES
from reference_cases import TUCSON_GHI_MAX, TUCSON_TZ, reference_settings, reference_spec


def _model(record: dict) -> BuildingModel:
    return BuildingModel(reference_spec(record), reference_settings(record), time_zone=TUCSON_TZ)


def _bear_columns(model: BuildingModel, B_d: np.ndarray) -> np.ndarray:
    """Our B_d in BEAR's input convention [Q_occ_poly, T_ground, T_out, a_1..a_M, ghi/ghi_max]."""
    heat = B_d[:, 3:]
    scale = model.ac_map * model.settings.max_power
    return np.column_stack([heat @ model.full_occ, B_d[:, 1], B_d[:, 0], heat * scale, B_d[:, 2] * TUCSON_GHI_MAX])


def test_cases_cover_the_reference(bear_reference):
    assert sorted(bear_reference) == sorted(CASES)


@pytest.mark.parametrize("case", CASES)
def test_discrete_matrices_match_bear(bear_reference, case):
    record = bear_reference[case]
    model = _model(record)
    d = model.discrete()
    assert d.dt == record["time_resolution"]
    np.testing.assert_allclose(d.A_d, np.array(record["A_d"]), rtol=1e-9, atol=0)
    np.testing.assert_allclose(_bear_columns(model, d.B_d), np.array(record["B_d"]), rtol=1e-9, atol=1e-300)


@pytest.mark.parametrize("case", CASES)
def test_connectivity_matches_bear(bear_reference, case):
    record = bear_reference[case]
    model = _model(record)
    connect = np.array(record["connectmap"])
    m = model.n_zones
    np.testing.assert_array_equal(model.network.K > 0, connect[:, :m] > 0)
    np.testing.assert_array_equal(model.network.k_out > 0, connect[:, m] > 0)


@pytest.mark.parametrize("case", CASES)
def test_trajectory_matches_bear(bear_reference, case):
    record = bear_reference[case]
    model = _model(record)
    stepper = model.stepper()
    m = model.n_zones
    target = float(record["target"][0])
    x = np.full(m, target)
    actions = np.array(record["actions"])
    observations = np.array(record["observations"])
    np.testing.assert_allclose(observations[0, :m], x)
    scale = model.ac_map * model.settings.max_power
    for k in range(len(actions)):
        x = stepper.step(k * model.settings.dt, x, record["OutTemp_first"][k], record["GroundTemp_first"][k],
                         record["ghi_first"][k] * TUCSON_GHI_MAX, q_air=actions[k] * scale,
                         activity=record["Occupancy_first"][k])
        np.testing.assert_allclose(x, observations[k + 1, :m], rtol=0, atol=1e-6)


def test_bear_formula_agrees_where_a_is_invertible(bear_reference):
    model = _model(bear_reference["OfficeMedium_HotDry_Tucson_default"])
    A, B, dt = model.ss.A, model.ss.B, model.settings.dt
    A_d = expm(A * dt)
    B_bear = np.linalg.solve(A, (A_d - np.eye(len(A))) @ B)
    np.testing.assert_allclose(model.discrete().B_d, B_bear, rtol=1e-9, atol=1e-12 * np.abs(B_bear).max())
