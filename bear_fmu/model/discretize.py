"""Exact discretisation of a continuous model over a step: zero-order hold, and the first-order hold's ramp.

Over a step of dt seconds with the inputs ramping linearly from u0 to u1,
    x(t + dt) = A_d x(t) + B_d u0 + B_ramp (u1 - u0),
A_d = expm(A dt), B_d = int_0^dt expm(A s) ds B, B_ramp = int_0^dt expm(A (dt - s)) (s / dt) ds B (the zero-order
hold is B_ramp's term left out). Both come from the augmented matrix exponential or, where A has a well
conditioned real eigendecomposition (`Modes`), from its eigenvalues alone: any step size then costs n
exponentials.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg
from scipy.linalg import expm

from .statespace import StateSpace

MODAL_RTOL = 1e-13  # a general eigendecomposition must reproduce scipy's expm this closely at every test step
MODAL_TEST_DT = (60.0, 3600.0, 86400.0)
_SERIES = 1e-2  # |lambda dt| below which the ramp factor is summed as its series (its closed form cancels)


@dataclass(frozen=True)
class DiscreteStateSpace:
    """x[k+1] = A_d x[k] + B_d u[k] (+ B_ramp (u[k+1] - u[k]) under the first-order hold) for a step of dt s."""

    A_d: np.ndarray
    B_d: np.ndarray
    dt: float
    B_ramp: np.ndarray | None = None


@dataclass(frozen=True)
class Modes:
    """A = V diag(lam) V_inv with real eigenvalues lam (1/s)."""

    lam: np.ndarray
    V: np.ndarray
    V_inv: np.ndarray


def _check_dt(dt: float) -> float:
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"step dt must be a positive finite number of seconds, got {dt!r}")
    return float(dt)


def phi(lam: np.ndarray, dt: float) -> np.ndarray:
    """The hold's factor per mode (s): (exp(lam dt) - 1) / lam, dt where lam = 0."""
    safe = np.where(lam == 0.0, 1.0, lam)
    return np.where(lam == 0.0, dt, np.expm1(lam * dt) / safe)


def ramp_phi(lam: np.ndarray, dt: float) -> np.ndarray:
    """The ramp's factor per mode (s): (exp(lam dt) - 1 - lam dt) / (lam^2 dt), dt / 2 where lam = 0."""
    x = lam * dt
    small = np.abs(x) < _SERIES
    safe = np.where(small, 1.0, x)
    closed = (np.expm1(safe) - safe) / (safe * safe)
    series = 0.5 + x * (1 / 6 + x * (1 / 24 + x * (1 / 120 + x * (1 / 720 + x / 5040))))
    return dt * np.where(small, series, closed)


def zoh(ss: StateSpace, dt: float, modes: Modes | None = None) -> DiscreteStateSpace:
    """Zero-order hold of a continuous model over dt seconds: from the modes where given (A_d = V e^(lam dt)
    V^-1, B_d = V phi V^-1 B: two products), else expm([[A, B], [0, 0]] dt), whose order n + m costs seconds
    for a thousand states.

    Both work for singular A (an adiabatic zone), where BEAR's A^-1 (A_d - I) B does not.
    """
    dt = _check_dt(dt)
    if modes is not None:
        return DiscreteStateSpace(A_d=(modes.V * np.exp(modes.lam * dt)) @ modes.V_inv,
                                  B_d=(modes.V * phi(modes.lam, dt)) @ (modes.V_inv @ ss.B), dt=dt)
    n, m = ss.n_states, ss.n_inputs
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = ss.A
    aug[:n, n:] = ss.B
    e = expm(aug * dt)
    return DiscreteStateSpace(A_d=e[:n, :n].copy(), B_d=e[:n, n:].copy(), dt=dt)


def hold_integral(ss: StateSpace, dt: float, modes: Modes | None = None) -> np.ndarray:
    """Phi (states, states; s) = int_0^dt expm(A s) ds of a step of dt s, so that A_d = I + Phi A and B_d = Phi B:
    from the modes where given (V phi V^-1), else the top right block of expm([[A, I], [0, 0]] dt)."""
    dt = _check_dt(dt)
    if modes is not None:
        return (modes.V * phi(modes.lam, dt)) @ modes.V_inv
    n = ss.n_states
    aug = np.zeros((2 * n, 2 * n))
    aug[:n, :n] = ss.A * dt
    aug[:n, n:] = np.eye(n) * dt
    return expm(aug)[:n, n:].copy()


def ramp(ss: StateSpace, dt: float, modes: Modes | None = None) -> np.ndarray:
    """B_ramp (states, inputs) of a step of dt s: from the modes where given, else expm of
    [[A dt, B dt, 0], [0, 0, I], [0, 0, 0]], whose top right block it is."""
    dt = _check_dt(dt)
    if modes is not None:
        return (modes.V * ramp_phi(modes.lam, dt)) @ (modes.V_inv @ ss.B)
    n, m = ss.n_states, ss.n_inputs
    aug = np.zeros((n + 2 * m, n + 2 * m))
    aug[:n, :n] = ss.A * dt
    aug[:n, n:n + m] = ss.B * dt
    aug[n:n + m, n + m:] = np.eye(m)
    return expm(aug)[:n, n + m:].copy()


def modes(ss: StateSpace, capacity: np.ndarray) -> Modes | None:
    """A's modes, or None where A has complex modes or its decomposition would lose accuracy.

    An RC network's A = C^-1 G with G symmetric is similar to the symmetric C^1/2 A C^-1/2 = U diag(lam) U^T:
    V = C^-1/2 U and V^-1 = U^T C^1/2, as well conditioned as the network (capacity: C's diagonal, J/K).
    Otherwise (BEAR's nominal occupants add a term that is not symmetric) a general eigendecomposition, kept
    only if it reproduces scipy's exponential to MODAL_RTOL at the test steps.
    """
    a = ss.A
    root = np.sqrt(np.asarray(capacity, dtype=float))
    sym = root[:, None] * a / root[None, :]
    if np.abs(sym - sym.T).max() <= 1e-13 * np.abs(sym).max():
        lam, u = linalg.eigh(0.5 * (sym + sym.T))
        return Modes(lam=lam, V=u / root[:, None], V_inv=u.T * root[None, :])
    lam, v = linalg.eig(a)
    if np.abs(lam.imag).max() > 1e-12 * max(1.0, float(np.abs(lam).max())):
        return None
    lam, v = lam.real, v.real
    try:
        v_inv = linalg.inv(v)
    except linalg.LinAlgError:
        return None
    found = Modes(lam=lam, V=v, V_inv=v_inv)
    for dt in MODAL_TEST_DT:
        d, m = zoh(ss, dt), zoh(ss, dt, found)
        want = np.hstack([d.A_d, d.B_d])
        if np.abs(np.hstack([m.A_d, m.B_d]) - want).max() > MODAL_RTOL * max(1.0, np.abs(want).max()):
            return None
    return found
