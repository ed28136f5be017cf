"""The flat, versioned data block the C step reads: everything one building's step needs, by name.

Layout (little-endian): the magic b"BEARBLK1", uint32 version, uint32 entry count, then per entry a name of
NAME_BYTES bytes (NUL-padded), uint32 type (0 float64, 1 int32), uint32 rows, uint32 cols, uint32 zero and
uint64 byte offset from the block's start; then the entries' data, each 8-byte aligned, row-major. The C step
(`bear_step.c`) looks entries up by name and refuses a block whose version or sizes it does not know.

What goes in is what the numpy step uses, as it uses it (`Step` and `EnvelopeGains`), so the two agree to
round-off: the step's heat map (sparse), the continuous model D = [A | Bc] over the compact step vector [x,
weather, q_nl, heat per state node] (sparse; the C step's Pade exponential unpacks it) with its modal
decomposition for any step size, and for some step sizes the hold's integral Phi (`discretize.hold_integral`):
F = [I + Phi A | Phi Bc] with the heat map folded in, as `step.transition` has it, which the C step applies as
x + Phi (D zc), reading Phi (n x n) where F would be n x (2n + 4) and, folded, far wider; under the envelope
physics the hourly tables and coefficients.
"""

from __future__ import annotations

import struct

import numpy as np
from scipy import sparse

from ..model import BuildingModel
from ..model.discretize import hold_integral
from ..model.step import heat_map
from ..model.statespace import N_WEATHER_INPUTS

MAGIC = b"BEARBLK1"
VERSION = 4
NAME_BYTES = 24
ENTRY = struct.Struct("<24sIIIIQ")
HEAD = struct.Struct("<8sII")
PHYSICS_CODES = {"classic": 0, "paper": 1, "envelope": 2}


def continuous_inputs(model: BuildingModel) -> np.ndarray:
    """Bc (states, 4 + states): the continuous model's inputs of the compact step vector [x, T_out, T_ground,
    ghi, q_nl, heat per state node], so that its F(dt) = [expm(A dt) | phi1(A dt) dt Bc]."""
    b = model.ss.B
    b_heat = b[:, N_WEATHER_INPUTS:]
    return np.hstack([b[:, :N_WEATHER_INPUTS], (b_heat[:, :model.n_zones] @ model.full_occ)[:, None], b_heat])


def modal(model: BuildingModel, bc: np.ndarray) -> dict[str, np.ndarray] | None:
    """The model's modes (`discretize.modes`) and V^-1 Bc: F for any step in one product; None without modes
    (the C step then uses its Pade exponential)."""
    found = model.modes
    if found is None:
        return None
    return {"modal_lambda": found.lam, "modal_V": found.V, "modal_Vinv": found.V_inv, "modal_Q": found.V_inv @ bc}


def _csr(name: str, matrix) -> dict[str, np.ndarray]:
    """A matrix (dense or sparse) as the entries name_indptr, name_indices, name_data of its CSR form, exact
    zeros left out."""
    csr = sparse.csr_matrix(matrix)
    csr.eliminate_zeros()
    csr.sort_indices()
    return {f"{name}_indptr": csr.indptr.astype(np.int32), f"{name}_indices": csr.indices.astype(np.int32),
            f"{name}_data": csr.data.astype(np.float64)}


def layout_table(model: BuildingModel) -> np.ndarray:
    """(blocks, 2) int32: each block's first index in z and its size, in `stepvector.BLOCKS` order."""
    return np.array([(first, size) for _, first, size, _, _ in model.layout.describe()], dtype=np.int32)


def _envelope_entries(model: BuildingModel) -> dict[str, np.ndarray]:
    """The envelope gains' tables and coefficients, as `EnvelopeGains.fill` uses them."""
    g = model.gains
    e: dict[str, np.ndarray] = {}
    has_solar = g.solar is not None
    has_schedules = g.schedules is not None
    e["flags"] = np.array([g._has_sun, has_solar, has_schedules, g._shared_hours], dtype=np.int32)
    if has_solar:
        e["sun_h"] = g._sun_h.reshape(g._solar_hours * 4, -1)
    e.update(_csr("face", g._face_rows))
    e["face_prefix"] = np.array([g._prefix], dtype=np.int32)
    n_in = g._inside.stop
    e["films_air"] = g._films_air.astype(np.int32)
    e["film_n_in"] = np.array([n_in], dtype=np.int32)
    e["film_area"], e["film_nominal"], e["film_g"] = g._film_area, g._film_nominal, g._film_g
    e["walton"] = np.vstack(g._walton)
    e["link_area"], e["link_eps"], e["link_hr"] = g._link_area, g._link_eps, g._link_hr
    e["star_g"] = g._star_g
    if g._forced is not None:
        e["film_eps"], e["film_hr"], e["forced"] = g._film_eps, g._film_hr, g._forced
    e["g_air"] = g.g_air
    e.update(_csr("H", g._H_T.T))  # an air node's balance sees its neighbours and its own heat only
    if has_schedules:
        e["gains_h"] = g._gains_h
        e["occupants_h"] = g._occupants
        e["activity_h"] = g._activity
        e["people_poly"] = g._people_poly.reshape(g._n_hours, -1)
        e["f_rad"] = np.broadcast_to(g.f_rad, (model.n_zones,)).astype(float)
        e["sky_h"] = g._sky
        e["dg_h"] = g._dg
        if g._vents:
            e["vent_zone"] = g._vent_zone.astype(np.int32)
            e["vent_limits"] = np.vstack(g._vent_limits)
            e["vent_g"] = g._vent_g
            e["vent_discharge"] = g._vent_discharge
            if g._vent_stack is not None:
                e["vent_stack"] = g._vent_stack
    return e


def model_entries(model: BuildingModel, held_dt: tuple[float, ...] = (3600.0,)) -> dict[str, np.ndarray]:
    """The named arrays of a building model's block, with the step sizes `held_dt` (s) held (their Phi)."""
    lay = model.layout
    bc = continuous_inputs(model)
    held = [hold_integral(model.ss, dt, model.modes) for dt in held_dt]
    e: dict[str, np.ndarray] = {
        "dims": np.array([lay.n_states, lay.n_zones, lay.size, PHYSICS_CODES[model.settings.physics], len(held)],
                         dtype=np.int32),
        "layout": layout_table(model),
        "full_occ": np.asarray(model.full_occ, dtype=float),
        **_csr("heat", heat_map(model)),
        **_csr("D", np.hstack([model.ss.A, bc])),  # the compact vector's derivative, which a held step takes
        "spread": model.zone_spread(),
    }
    if held:
        e["held_dt"] = np.array(held_dt, dtype=float)
        e["held_Phi"] = np.vstack(held)
    decomposition = modal(model, bc)
    if decomposition is not None:
        e.update(decomposition)
    if model.gains is not None:
        e.update(_envelope_entries(model))
    return e


def pack(entries: dict[str, np.ndarray]) -> bytes:
    """The block of named arrays (float64 or int32, 1-D or 2-D)."""
    arrays = []
    for name, value in entries.items():
        a = np.asarray(value)
        if a.dtype.kind in "iub":
            a = np.ascontiguousarray(a, dtype="<i4")
        elif a.dtype.kind == "f":
            a = np.ascontiguousarray(a, dtype="<f8")
        else:
            raise TypeError(f"block entry {name!r}: {a.dtype} is neither float nor integer")
        if a.ndim > 2 or len(name.encode()) >= NAME_BYTES:
            raise ValueError(f"block entry {name!r}: {a.ndim} dimensions or a name of {NAME_BYTES} bytes or more")
        arrays.append((name, a))
    offset = HEAD.size + ENTRY.size * len(arrays)
    table, data = [], []
    for name, a in arrays:
        offset += -offset % 8
        rows, cols = a.shape if a.ndim == 2 else (a.size, 1)
        table.append(ENTRY.pack(name.encode(), 0 if a.dtype.kind == "f" else 1, rows, cols, 0, offset))
        data.append((offset, a.tobytes()))
        offset += a.nbytes
    out = bytearray(offset)
    out[:HEAD.size] = HEAD.pack(MAGIC, VERSION, len(arrays))
    out[HEAD.size:HEAD.size + ENTRY.size * len(arrays)] = b"".join(table)
    for start, raw in data:
        out[start:start + len(raw)] = raw
    return bytes(out)


def model_block(model: BuildingModel, held_dt: tuple[float, ...] = (3600.0,)) -> bytes:
    """The C step's data block of a building model (see the module docstring)."""
    return pack(model_entries(model, held_dt))


def unpack(block: bytes) -> dict[str, np.ndarray]:
    """The named arrays of a block (the inverse of `pack`; 1-D entries come back as 1-D)."""
    magic, version, count = HEAD.unpack_from(block, 0)
    if magic != MAGIC or version != VERSION:
        raise ValueError(f"not a bear-fmu data block of version {VERSION} (magic {magic!r}, version {version})")
    out = {}
    for i in range(count):
        name, kind, rows, cols, _, offset = ENTRY.unpack_from(block, HEAD.size + i * ENTRY.size)
        dtype = "<f8" if kind == 0 else "<i4"
        a = np.frombuffer(block, dtype=dtype, count=rows * cols, offset=offset)
        out[name.rstrip(b"\0").decode()] = a if cols == 1 else a.reshape(rows, cols)
    return out

