"""The "c" runtime: an FMU whose binary needs libc and libm only, its C sources in the FMU's sources/.

Its FMI layer (c_runtime/fmi2_c.c) runs the building step of bear_fmu/native/bear_step.c on data blocks that
bear_fmu/native/block.py writes, one per physics the FMU offers; what the layer needs besides (variables, value
references, bounds, start values, which parameters are fixed at build time) goes into resources/config.txt, and
the hourly weather into resources/weather.bin (formats: the top of fmi2_c.c). The shared library is compiled
once per source version and compiler with x86-64 baseline flags, cached like the native runtime's.

FMPy's `fmpy compile` rebuilds the binary from sources/ with its generic CMake project, which links no libm: that
binary loads in hosts that have libm already (any Python); other hosts need it built with
CMAKE_C_STANDARD_LIBRARIES=-lm (`fmpy.build.build_platform_binary(..., cmake_options=...)`).
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import struct
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from bear_fmu.cache import cache_dir
from bear_fmu.model import BuildingModel, BuildingSpec, ModelSettings
from bear_fmu.native import block as native_block
from bear_fmu.native.block import PHYSICS_CODES, model_block

from .native import NativeBuildError, _compiler, fmi_platform
from .runtime.layout import KIND_INPUT, KIND_OUTPUT, KIND_PARAMETER, Variable, build_layout

LAYER_DIR = Path(__file__).resolve().parent / "c_runtime"
STEP_DIR = Path(native_block.__file__).resolve().parent  # bear_step.c and .h, beside the block writer
CFLAGS = ("-std=c99", "-O3", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra")
CONFIG_HEADER = "bear-fmu-c-config 2"
CONFIG_FILE, WEATHER_FILE = "config.txt", "weather.bin"
WEATHER_MAGIC, WEATHER_VERSION = b"BEARWTH1", 1
STATE_MAGIC, STATE_VERSION, STATE_HEAD = b"BEARCST1", 2, 80  # fmi2_c.c's serialised state: its head, then x
KIND_FIXED = 3  # a parameter kept at its build-time value (fmi2_c.c refuses another)
# Parameters the C layer applies itself (by field name: zone[i].<field> or the name); the others change the
# building's network, which only the Python model builder makes.
APPLIED = ("T_start", "ac_map", "max_power", "physics", "use_embedded_weather", "scheduled_gains",
           "scheduled_occupants", "warmup_days")
# The build settings behind fixed parameters whose setting has another form than <name>=... (U-values, time_zone:
# see _hint).
REBUILD = {"full_occ": "full_occ=[...]"}


def is_c_runtime(fmu_path: str | os.PathLike[str]) -> bool:
    """Whether an FMU file is this runtime's (its resources/config.txt opens with CONFIG_HEADER)."""
    with zipfile.ZipFile(fmu_path) as archive:
        try:
            head = archive.read(f"resources/{CONFIG_FILE}")[:len(CONFIG_HEADER) + 1]
        except KeyError:
            return False
    return head.decode("utf-8", "replace").splitlines()[:1] == [CONFIG_HEADER]


def state_vector(state: bytes | memoryview) -> np.ndarray:
    """The model's state x (n_x, degC; a view) in a serialised FMU state of this runtime (fmi2_c.c's format:
    magic, version, ..., n_x at byte 48, x from byte 80); ValueError for any other state."""
    if bytes(state[:8]) != STATE_MAGIC or struct.unpack_from("=I", state, 8)[0] != STATE_VERSION:
        raise ValueError(f"not a c-runtime FMU state of version {STATE_VERSION} (it opens with "
                         f"{bytes(state[:12])!r})")
    n_x = struct.unpack_from("=I", state, 48)[0]
    return np.frombuffer(state, dtype=np.float64, count=n_x, offset=STATE_HEAD)


def sources() -> list[tuple[str, Path]]:
    """(name in the FMU's sources/, file) of the C files of a c-runtime FMU; the .c files are compiled."""
    return [("fmi2_c.c", LAYER_DIR / "fmi2_c.c"), ("fmi2_c.h", LAYER_DIR / "fmi2_c.h"),
            ("bear_step.c", STEP_DIR / "bear_step.c"), ("bear_step.h", STEP_DIR / "bear_step.h")]


def compiled_sources() -> list[str]:
    """The names of the sources a build compiles (modelDescription.xml's SourceFiles)."""
    return [name for name, _ in sources() if name.endswith(".c")]


def c_library() -> Path:
    """The compiled library, built on first use into the user cache (atomically: temp file + rename).

    Compiled in a scratch folder from copies named as in the FMU, so no path of this machine gets into it.
    """
    _, suffix = fmi_platform()
    compiler = _compiler()
    extra = ("-Wl,--no-undefined",) if sys.platform.startswith("linux") else ()
    files = sources()
    missing = [str(path) for _, path in files if not path.is_file()]
    if missing:
        raise NativeBuildError(f"the c runtime's sources are missing: {', '.join(missing)}")
    h = hashlib.sha256(repr((compiler, CFLAGS, extra)).encode())
    for name, path in files:
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    target = cache_dir() / "c_runtime" / f"bear_c-{h.hexdigest()[:16]}{suffix}"
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="bear-c-") as tmp:
        for name, path in files:
            shutil.copyfile(path, Path(tmp) / name)
        out = f"library{suffix}"
        command = [*compiler, *CFLAGS, *compiled_sources(), "-o", out, *extra, "-lm"]
        try:
            result = subprocess.run(command, capture_output=True, text=True, cwd=tmp)
        except FileNotFoundError as exc:
            raise NativeBuildError(f"no C compiler found ({compiler[0]}): set CC or install gcc/clang") from exc
        if result.returncode != 0:
            raise NativeBuildError(f"compiling the c runtime failed ({shlex.join(command)}):\n{result.stderr}")
        fd, partial = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=suffix)
        os.close(fd)
        try:
            shutil.copyfile(Path(tmp) / out, partial)
            os.replace(partial, target)
        finally:
            Path(partial).unlink(missing_ok=True)
    return target


def _bits(value: float) -> str:
    """A float64 as the 16 hex digits of its IEEE bits (exact, and independent of the C library's locale)."""
    return struct.pack(">d", value).hex()


def _field(name: str) -> str:
    """The field of a per-zone variable name (zone[i].<field>), else the name."""
    return name.split(".", 1)[1] if name.startswith("zone[") else name


def _hint(name: str) -> str:
    """How a fixed parameter gets another value."""
    field = _field(name)
    if field.startswith("U_"):
        return "rebuild the FMU with --set u_values=[...]"
    if field == "time_zone":
        return "it is the embedded weather's: rebuild the FMU with a weather file of that time zone"
    return f"rebuild the FMU with --set {REBUILD.get(field, field + '=...')}"


def _kind(v: Variable) -> int:
    """The causality code of a variable for the C layer (KIND_FIXED for the parameters it cannot apply)."""
    if v.causality == "parameter":
        return KIND_PARAMETER if _field(v.name) in APPLIED else KIND_FIXED
    return {"output": KIND_OUTPUT, "input": KIND_INPUT}[v.causality]


def config_text(config: dict[str, Any]) -> bytes:
    """resources/config.txt of an FMU (its builder config): identity, sizes, files, one line per variable."""
    lay = build_layout(config)
    lines = [CONFIG_HEADER, f"guid {config['guid']}", f"digest {config['digest'][:32]}",
             f"zones {lay.n_zones}",
             f"variables {len(lay.reals)} {len(lay.integers)} {len(lay.booleans)}", f"weather {WEATHER_FILE}"]
    lines += [f"physics {name} {PHYSICS_CODES[name]} {block_file(name)}" for name in config["physics_names"]]
    for v in lay.variables:
        kind = _kind(v)
        if v.type == "Real":
            start = np.nan if v.start is None else float(v.start)
            lo = -np.inf if v.min is None else float(v.min)
            hi = np.inf if v.max is None else float(v.max)
            values = f"R {v.vr} {kind} {_bits(start)} {_bits(lo)} {_bits(hi)}"
        else:
            lo, hi = (0, 1) if v.type == "Boolean" else (int(v.min), int(v.max))
            values = f"{'B' if v.type == 'Boolean' else 'I'} {v.vr} {kind} {int(v.start)} {lo} {hi}"
        lines.append(f"var {values} {v.name}" + (f" {_hint(v.name)}" if kind == KIND_FIXED else ""))
    # whitespace collapsed: a note is one line of the file
    lines += [f"note {v.vr} {' '.join(v.note.split())}" for v in lay.variables if v.note]
    return ("\n".join(lines) + "\n").encode()


def weather_bytes(hourly: np.ndarray, ground: list[float]) -> bytes:
    """resources/weather.bin: the hourly WEATHER_COLUMNS (degC, W/m2) and the 12 monthly ground temperatures."""
    rows = np.ascontiguousarray(hourly, dtype="<f8")
    head = WEATHER_MAGIC + struct.pack("<IIII", WEATHER_VERSION, rows.shape[0], rows.shape[1], 0)
    return head + np.asarray(ground, dtype="<f8").tobytes() + rows.tobytes()


def block_file(physics: str) -> str:
    """The resources file of a physics' data block."""
    return f"block-{physics}.bin"


def blocks(config: dict[str, Any]) -> list[tuple[str, bytes]]:
    """(file, data block) per physics the FMU offers: the building as the Python runtimes build it from the config,
    the discretisation of the default step held."""
    spec = BuildingSpec.from_dict(config["spec"])
    settings = ModelSettings.from_dict(config["settings"])
    time_zone = float(config["weather"]["time_zone"])
    return [(block_file(name), model_block(BuildingModel(spec, settings.with_(physics=name), time_zone=time_zone),
                                           held_dt=(float(settings.dt),)))
            for name in config["physics_names"]]
