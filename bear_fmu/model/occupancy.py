"""Occupant sensible heat per person (W), EnergyPlus's polynomial in activity m (W/person) and T (degC)."""

from __future__ import annotations

import numpy as np

# Coefficients of 1, m, m^2, T, T m, T m^2, T^2, T^2 m, T^2 m^2 (EnergyPlus Engineering Reference).
C1, C2, C3 = 6.461927, 0.946892, 0.0000255737
C4, C5, C6 = 7.139322, -0.0627909, 0.0000589172
C7, C8, C9 = -0.19855, 0.000940018, -0.00000149532

LINEAR_T = C4  # the part linear in T alone: BEAR keeps it in the state matrix


def sensible_heat_nonlinear(m: float | np.ndarray, t: float | np.ndarray) -> float | np.ndarray:
    """Sensible heat per person in W without the C4*T term (BEAR's Q_occ_poly)."""
    return C1 + C2 * m + C3 * m * m + t * (C5 * m + C6 * m * m) + t * t * (C7 + C8 * m + C9 * m * m)


def sensible_heat_in_t(m: float | np.ndarray) -> tuple:
    """(a0, a1, a2): the sensible heat per person at activity m is a0 + a1 T + a2 T^2 W (T in degC)."""
    return C1 + C2 * m + C3 * m * m, LINEAR_T + C5 * m + C6 * m * m, C7 + C8 * m + C9 * m * m


def sensible_heat(m: float | np.ndarray, t: float | np.ndarray) -> float | np.ndarray:
    """Sensible heat per person in W at activity m (W/person) and air temperature t (degC)."""
    return sensible_heat_nonlinear(m, t) + LINEAR_T * t
