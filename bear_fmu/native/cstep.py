"""The C step from Python: the compiled bear_step.c through ctypes, behind the numpy step's own interface.

The library is built when the package is installed (pyproject's ext-modules, a plain shared library with no
Python API); where it is missing (no C compiler at install time) `stepper` warns once and gives the numpy step.
"""

from __future__ import annotations

import ctypes
import importlib.machinery
import os
import warnings
import weakref
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..model import BuildingModel
from ..model.step import Step
from .block import model_block

LIBRARY_STEM = "_bear_step"
NOT_BUILT = "the C step was not built with this install (no C compiler?): reinstall with one"
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)
_D = ctypes.c_double
MIN_WORK_PER_THREAD = 2_000_000  # multiply-adds (about 2 n^2 a copy: its n x n product, its vector) per thread


def batch_threads() -> int:
    """Threads a large batch steps on: OMP_NUM_THREADS where set (as BLAS reads it; Ray sets it to a worker's
    CPUs), else the cores this process may run on."""
    value = os.environ.get("OMP_NUM_THREADS", "")
    if value.strip().isdigit() and int(value) > 0:
        return int(value)
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


@lru_cache(maxsize=1)
def _pool(workers: int, pid: int) -> ThreadPoolExecutor:
    """The threads that step the other shares of a batch (ctypes lets go of the GIL during the C call); pid: a
    forked child has none of its parent's threads, so it makes its own pool."""
    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="bear-step")


@lru_cache(maxsize=1)
def c_library() -> ctypes.CDLL | None:
    """The compiled C step next to this module, or None where the install did not build it."""
    here = Path(__file__).resolve().parent
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = here / f"{LIBRARY_STEM}{suffix}"
        if path.is_file():
            lib = ctypes.CDLL(str(path))
            break
    else:
        return None
    lib.bear_open.restype = ctypes.c_void_p
    lib.bear_open.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_char_p, ctypes.c_size_t]
    lib.bear_close.argtypes = [ctypes.c_void_p]
    lib.bear_build_info.restype = ctypes.c_char_p
    lib.bear_error.restype = ctypes.c_char_p
    lib.bear_error.argtypes = [ctypes.c_void_p]
    lib.bear_step.argtypes = [ctypes.c_void_p, _D, _D, ctypes.c_void_p, _D, _D, _D, _D, _D, ctypes.c_void_p, _D,
                              ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_void_p]
    lib.bear_step_ramp.argtypes = [ctypes.c_void_p, _D, _D, ctypes.c_void_p, _D, _D, _D, _D, _D, ctypes.c_void_p,
                                   ctypes.c_void_p, _D, ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_void_p]
    lib.bear_step_batch.argtypes = [ctypes.c_void_p, _D, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                                    ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                    ctypes.c_int, ctypes.c_int, ctypes.c_void_p]
    lib.bear_transition.argtypes = [ctypes.c_void_p, _D, ctypes.c_void_p]
    lib.bear_ideal_loads.argtypes = [ctypes.c_void_p, _D, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                                     ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int,
                                     ctypes.c_void_p, ctypes.c_void_p, _D, _D, ctypes.c_void_p, ctypes.c_void_p]
    lib.bear_ideal_heat.argtypes = [ctypes.c_void_p, _D, _D, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                    ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, _D, _D,
                                    ctypes.c_void_p]
    lib.bear_n_states.argtypes = [ctypes.c_void_p]
    lib.bear_people_heat.argtypes = [ctypes.c_void_p, _D, ctypes.c_void_p, ctypes.c_void_p]
    lib.bear_env_step.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
    lib.bear_vector.argtypes = [ctypes.c_void_p, _D, ctypes.c_void_p, _D, _D, _D, _D, _D, ctypes.c_void_p, _D,
                                ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_void_p]
    return lib


def build_info() -> str:
    """What built the C step (compiler, optimisation, vector instructions assumed), or why there is none."""
    lib = c_library()
    return "not built (numpy step)" if lib is None else lib.bear_build_info().decode()


class CKernel:
    """One bear_model of the C library on a data block (the block is kept for the model's lifetime)."""

    def __init__(self, block: bytes):
        lib = c_library()
        if lib is None:
            raise RuntimeError(NOT_BUILT)
        self.lib = lib
        self._block = ctypes.create_string_buffer(block, len(block))  # malloc'd: 8-byte aligned, as bear_open needs
        error = ctypes.create_string_buffer(512)
        self.ptr = lib.bear_open(self._block, len(block), error, len(error))
        if not self.ptr:
            raise ValueError(f"the C step refused the data block: {error.value.decode()}")
        self._finalizer = weakref.finalize(self, lib.bear_close, self.ptr)
        self._twins: list[CKernel] = []  # more bear_models of the block: a thread's share of a batch each

    def _shares(self, copies: int, n: int) -> list[tuple[CKernel, int, int]]:
        """(kernel, first copy, count) per thread for a batch of copies of n states: one bear_model a thread, as
        each has its own work space, and only as many threads as have MIN_WORK_PER_THREAD each (a paper
        building's step is too small to hand over: the hand-off costs tens of microseconds)."""
        worth = copies * 2 * n * n // MIN_WORK_PER_THREAD
        if worth < 2:  # the common small batch: no thread count to look up, no split to make
            return [(self, 0, copies)]
        threads = max(1, min(batch_threads(), copies, worth))
        while len(self._twins) < threads - 1:
            self._twins.append(CKernel(self._block.raw))
        bounds = np.linspace(0, copies, threads + 1).round().astype(int)
        return [(k, int(a), int(b - a)) for k, a, b in zip([self, *self._twins], bounds[:-1], bounds[1:])]

    def error(self) -> str:
        """The C step's last error message."""
        return self.lib.bear_error(self.ptr).decode()

    def step(self, dt: float, m: int, t, x: np.ndarray, t_out, t_ground, ghi, dni, dhi, q_air: np.ndarray | None,
             activity, occupants: np.ndarray | None, internal_gains: bool, people: bool,
             out: np.ndarray | None) -> np.ndarray:
        """The state (degC) after a step of dt s from x (n,) or a batch (N, n) of a building of m zones at t: the
        arguments of `Step.step`."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 1:
            x = np.ascontiguousarray(x)
            if out is None or not (out.flags.c_contiguous and out.dtype == np.float64):
                result = np.empty(x.shape[0])
            else:
                result = out
            q = None if q_air is None else _doubles(q_air, (m,))
            occ = None if occupants is None else _doubles(occupants, (m,))
            if self.lib.bear_step(self.ptr, dt, float(t), x.ctypes.data, float(t_out), float(t_ground), float(ghi),
                                  float(dni), float(dhi), _address(q), float(activity), _address(occ),
                                  bool(internal_gains), bool(people), result.ctypes.data):
                raise ValueError(self.error())
        else:
            copies = x.shape[0]
            x = np.ascontiguousarray(x)
            result = out if (out is not None and out.flags.c_contiguous and out.dtype == np.float64) \
                else np.empty_like(x)
            weather = np.empty((copies, 5))
            for j, value in enumerate((t_out, t_ground, ghi, dni, dhi)):
                weather[:, j] = value
            q = None if q_air is None else _doubles(q_air, (copies, m))
            occ = None if occupants is None else _doubles(occupants, (copies, m))
            arrays = (_doubles(t, (copies,)), x, weather, q, _doubles(activity, (copies,)), occ, result)
            self._batch(dt, arrays, (1, x.shape[1], 5, m, 1, m, x.shape[1]), internal_gains, people)
        if out is not None and result is not out:
            out[...] = result
            return out
        return result

    def _batch(self, dt: float, arrays: tuple[np.ndarray | None, ...], widths: tuple[int, ...],
               internal_gains: bool, people: bool) -> None:
        """bear_step_batch on the arrays (t, x, weather, q_air, activity, occupants, x_next; None: not given) of
        widths values a copy, in shares over the batch threads (`batch_threads`); ValueError: the first failed
        share's error."""
        def share(kernel: CKernel, first: int, count: int) -> int:
            at = [None if a is None else a.ctypes.data + 8 * first * w for a, w in zip(arrays, widths)]
            return self.lib.bear_step_batch(kernel.ptr, dt, count, *at[:6], bool(internal_gains), bool(people),
                                            at[6])

        shares = self._shares(*arrays[1].shape)
        others = [_pool(len(shares) - 1, os.getpid()).submit(share, *s) for s in shares[1:]]
        statuses = [share(*shares[0])] + [f.result() for f in others]
        for (kernel, _, _), status in zip(shares, statuses):
            if status:
                raise ValueError(kernel.error())

    def step_ramp(self, dt: float, m: int, t: float, x: np.ndarray, t_out: float, t_ground: float, ghi: float,
                  dni: float, dhi: float, end, q_air: np.ndarray | None, activity: float,
                  occupants: np.ndarray | None, internal_gains: bool, people: bool) -> np.ndarray:
        """One building's state (degC) after a step of dt s under a first-order hold of the weather: end = (T_out,
        ghi, dni, dhi) at t + dt (`Step.step`'s end); the other arguments as `step`'s."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        result, end_c = np.empty(x.shape[0]), _doubles(end, (4,))
        q = None if q_air is None else _doubles(q_air, (m,))
        occ = None if occupants is None else _doubles(occupants, (m,))
        if self.lib.bear_step_ramp(self.ptr, dt, float(t), x.ctypes.data, float(t_out), float(t_ground), float(ghi),
                                   float(dni), float(dhi), end_c.ctypes.data, _address(q), float(activity),
                                   _address(occ), bool(internal_gains), bool(people), result.ctypes.data):
            raise ValueError(self.error())
        return result

    def ideal_loads(self, dt: float, t: np.ndarray, x: np.ndarray, site: np.ndarray, q_other: np.ndarray,
                    occupants: np.ndarray, internal_gains: bool, rows: np.ndarray, controlled: np.ndarray,
                    heating: float, cooling: float, active: np.ndarray) -> np.ndarray:
        """The ideal controller's heat (steps, m) in W over steps of dt s from state x (n, degC): t (steps) s, site
        (steps, 6) the site inputs (T_out, T_ground, ghi, dni, dhi, activity), q_other and occupants (steps, m),
        rows (m, m + films) F's zone-air rows over z's air and film blocks (`Step.response_rows`), controlled (m)
        and active (steps) flags, the band [heating, cooling] degC (bear_step.h's bear_ideal_loads;
        validation.compare.ideal_control the reference)."""
        steps, m = np.shape(q_other)
        q = np.empty((steps, m))
        x = np.array(x, dtype=np.float64)  # the C loop leaves its last state there
        t_c, site_c, q_other_c, occ_c, b_c, controlled_c = _controller_tables(t, site, q_other, occupants, rows,
                                                                              controlled)
        active_c = np.ascontiguousarray(np.broadcast_to(active, (steps,)), dtype=np.uint8)
        if self.lib.bear_ideal_loads(self.ptr, dt, steps, t_c.ctypes.data, x.ctypes.data, site_c.ctypes.data,
                                     q_other_c.ctypes.data, occ_c.ctypes.data, bool(internal_gains),
                                     b_c.ctypes.data, controlled_c.ctypes.data, float(heating), float(cooling),
                                     active_c.ctypes.data, q.ctypes.data):
            raise ValueError(self.error())
        return q

    def ideal_heat(self, dt: float, t: np.ndarray, site: np.ndarray, q_other: np.ndarray, occupants: np.ndarray,
                   internal_gains: bool, rows: np.ndarray, controlled: np.ndarray, heating: float,
                   cooling: float) -> Callable[[int, np.ndarray], np.ndarray]:
        """heat(k, x): the ideal controller's heat (m, W; a buffer re-used by the next call) of step k from state x
        (n, degC, C-contiguous float64) as `ideal_loads`'s step k (active) gives it, x unchanged and no step taken
        (bear_step.h's bear_ideal_heat); the tables as `ideal_loads` takes them, made C-contiguous once here."""
        steps, m = np.shape(q_other)
        q = np.empty(m)
        tables = _controller_tables(t, site, q_other, occupants, rows, controlled)
        t_c, site_c, q_other_c, occ_c, b_c, controlled_c = tables
        fn, ptr, gains = self.lib.bear_ideal_heat, self.ptr, bool(internal_gains)
        site_at, q_at, occ_at = site_c.ctypes.data, q_other_c.ctypes.data, occ_c.ctypes.data
        rows_at, flags_at, q_out = b_c.ctypes.data, controlled_c.ctypes.data, q.ctypes.data
        n, row = self.lib.bear_n_states(ptr), 8 * m

        def heat(k: int, x: np.ndarray) -> np.ndarray:
            if not 0 <= k < steps or x.shape != (n,) or x.dtype != np.float64 or not x.flags.c_contiguous:
                raise ValueError(f"ideal heat of step {k} (0..{steps - 1}) from a state of shape {x.shape}, "
                                 f"{x.dtype}: needs C-contiguous float64 ({n},)")
            if fn(ptr, dt, t_c[k], x.ctypes.data, site_at + 48 * k, q_at + row * k, occ_at + row * k, gains, rows_at,
                  flags_at, float(heating), float(cooling), q_out):
                raise ValueError(self.error())
            return q

        heat.keep = (tables, q)  # what the addresses point into
        return heat

    def transition(self, dt: float, n: int, size: int) -> np.ndarray:
        """F (n, size) of a step of dt s as the C step computes it."""
        f = np.empty((n, size))
        if self.lib.bear_transition(self.ptr, dt, f.ctypes.data):
            raise ValueError(self.error())
        return f


def _controller_tables(t, site, q_other, occupants, rows, controlled) -> tuple[np.ndarray, ...]:
    """The ideal controller's tables as the C loop reads them: t (steps), site (steps, 6), q_other and occupants
    (steps, m), rows (m, m + films) transposed, C-contiguous float64, controlled (m) uint8; copies only where
    needed."""
    steps, m = np.shape(q_other)
    return (_doubles(t, (steps,)), _doubles(site, (steps, 6)), _doubles(q_other, (steps, m)),
            _doubles(occupants, (steps, m)), _doubles(np.transpose(rows), (np.shape(rows)[1], m)),
            np.ascontiguousarray(np.broadcast_to(controlled, (m,)), dtype=np.uint8))


def _address(a: np.ndarray | None) -> int | None:
    """The data address of a C-contiguous float64 array (None stays None)."""
    return None if a is None else a.ctypes.data


def _doubles(value, shape: tuple[int, ...]) -> np.ndarray:
    """value as a C-contiguous float64 array of this shape (broadcast), a copy only where needed."""
    a = np.asarray(value, dtype=np.float64)
    if a.shape != shape:
        a = np.broadcast_to(a, shape)
    return np.ascontiguousarray(a)


class CStep(Step):
    """The numpy step (`Step`) whose `step` runs in C: the same arguments, the same result to round-off.

    `vector` (and so `response`) runs in C too; `F` stays the numpy step's. The C step holds the discretisation
    of this dt and the continuous model, so it also steps any other size exactly (`transition`).
    """

    def __init__(self, model: BuildingModel, d):
        super().__init__(model, d)
        self.kernel = CKernel(model_block(model, (d.dt,)))
        self._lib, self._ptr = self.kernel.lib, self.kernel.ptr
        self._c_step, self._c_ramp = self._lib.bear_step, self._lib.bear_step_ramp
        self._x_in, self._q_in, self._occ_in = np.zeros(self.n), np.zeros(self.m), np.zeros(self.m)
        self._end = np.zeros(4)
        self._x_at, self._q_at, self._occ_at, self._end_at = (a.ctypes.data for a in (self._x_in, self._q_in,
                                                                                        self._occ_in, self._end))

    def step(self, t, x: np.ndarray, t_out, t_ground, ghi, dni=0.0, dhi=0.0, q_air: np.ndarray | None = None,
             activity=120.0, occupants: np.ndarray | None = None, internal_gains: bool = True, people: bool = True,
             out: np.ndarray | None = None, end: tuple[float, float, float, float] | None = None) -> np.ndarray:
        """The state (degC) after dt from state x at t (see `Step`, also for `end`); `out` may be x itself."""
        if type(x) is not np.ndarray or x.ndim != 1:
            if end is not None:
                raise ValueError("a first-order hold (end=...) steps one building, not a batch")
            return self.kernel.step(self.dt, self.m, t, x, t_out, t_ground, ghi, dni, dhi, q_air, activity,
                                    occupants, internal_gains, people, out)
        # One building: through this step's own buffers, whose addresses are known (asking numpy for an array's
        # address costs more than copying a few hundred values).
        self._x_in[:] = x
        q = None
        if q_air is not None:
            self._q_in[:] = q_air
            q = self._q_at
        occ = None
        if occupants is not None:
            self._occ_in[:] = occupants
            occ = self._occ_at
        if end is None:
            failed = self._c_step(self._ptr, self.dt, t, self._x_at, t_out, t_ground, ghi, dni, dhi, q, activity,
                                  occ, internal_gains, people, self._x_at)
        else:
            self._end[:] = end
            failed = self._c_ramp(self._ptr, self.dt, t, self._x_at, t_out, t_ground, ghi, dni, dhi, self._end_at, q,
                                  activity, occ, internal_gains, people, self._x_at)
        if failed:
            raise ValueError(self.kernel.error())
        if out is None:
            return self._x_in.copy()
        out[:] = self._x_in
        return out

    def people_heat(self, t: float, t_air: np.ndarray) -> np.ndarray:
        """The scheduled occupants' sensible heat per zone (W) at t s and zone air t_air (degC), in C: the
        envelope gains' `people_heat` of one building (zeros under the other physics)."""
        self._occ_in[:] = t_air
        heat = np.empty(self.m)
        self._lib.bear_people_heat(self._ptr, t, self._occ_at, heat.ctypes.data)
        return heat

    def vector(self, t, x: np.ndarray, t_out, t_ground, ghi, dni=0.0, dhi=0.0, q_air: np.ndarray | None = None,
               activity=120.0, occupants: np.ndarray | None = None, internal_gains: bool = True,
               people: bool = True) -> np.ndarray:
        """The step vector z of the step from t s, computed in C (a new array; (N, size) for a batch)."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        if x.ndim == 1:
            return self._vector_one(t, x, t_out, t_ground, ghi, dni, dhi, q_air, activity, occupants,
                                    internal_gains, people)
        copies = x.shape[0]
        t, t_out, t_ground, ghi, dni, dhi, activity = (np.broadcast_to(np.asarray(v, dtype=np.float64), (copies,))
                                                       for v in (t, t_out, t_ground, ghi, dni, dhi, activity))
        q = None if q_air is None else _doubles(q_air, (copies, self.m))
        occ = None if occupants is None else _doubles(occupants, (copies, self.m))
        return np.stack([self._vector_one(t[i], x[i], t_out[i], t_ground[i], ghi[i], dni[i], dhi[i],
                                          None if q is None else q[i], activity[i], None if occ is None else occ[i],
                                          internal_gains, people) for i in range(copies)])

    def _vector_one(self, t, x, t_out, t_ground, ghi, dni, dhi, q_air, activity, occupants, internal_gains,
                    people) -> np.ndarray:
        """One copy's step vector from bear_vector."""
        z = np.empty(self.layout.size)
        q = None if q_air is None else _doubles(q_air, (self.m,))
        occ = None if occupants is None else _doubles(occupants, (self.m,))
        if self._lib.bear_vector(self._ptr, float(t), x.ctypes.data, float(t_out), float(t_ground), float(ghi),
                                 float(dni), float(dhi), _address(q), float(activity), _address(occ),
                                 bool(internal_gains), bool(people), z.ctypes.data):
            raise ValueError(self.kernel.error())
        return z

    def transition(self, dt: float | None = None) -> np.ndarray:
        """F (n, size) of a step of dt s (default: this step's) as the C step computes it."""
        return self.kernel.transition(self.dt if dt is None else float(dt), self.n, self.layout.size)


_warned = False


def stepper(model: BuildingModel, dt: float | None = None, backend: str = "auto") -> Step:
    """The fastest step of a model over dt s: the C step ("c"), the numpy step ("numpy"), or the C step where it
    was built and the numpy step with a warning where not ("auto")."""
    global _warned
    if backend not in ("auto", "c", "numpy"):
        raise ValueError(f"backend must be 'auto', 'c' or 'numpy', got {backend!r}")
    d = model.discrete(dt)
    if backend == "numpy":
        return Step(model, d)
    if c_library() is None:
        if backend == "c":
            raise RuntimeError(NOT_BUILT)
        if not _warned:
            warnings.warn("bear-fmu's C step was not built with this install (no C compiler?): stepping with numpy, "
                          "several times slower", RuntimeWarning, stacklevel=2)
            _warned = True
        return Step(model, d)
    return CStep(model, d)
