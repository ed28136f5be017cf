"""The native runtime's shared library: fmu_build/native/bear_fmi2.c compiled once per source version, cached.

The library uses CPython's stable ABI (3.10+) and does not link libpython (it takes the host's), so one
build serves every FMU and every Python 3.10+ on the platform.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shlex
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

from bear_fmu.cache import cache_dir

SOURCE = Path(__file__).resolve().parent / "native" / "bear_fmi2.c"
FMI_HEADER = Path(__file__).resolve().parent / "c_runtime" / "fmi2_c.h"  # the FMI 2.0 declarations both C layers use
CFLAGS = ("-shared", "-fPIC", "-O2", "-fvisibility=hidden")


class NativeBuildError(RuntimeError):
    """The FMU's C library could not be compiled here."""


def fmi_platform() -> tuple[str, str]:
    """The FMI 2.0 binaries folder and library suffix of this machine, e.g. ("linux64", ".so")."""
    machine = platform.machine().lower()
    if machine in ("x86_64", "amd64") and sys.platform.startswith("linux"):
        return "linux64", ".so"
    if machine in ("x86_64", "arm64") and sys.platform == "darwin":
        return "darwin64", ".dylib"
    raise NativeBuildError(f"building FMUs is supported on x86-64 Linux and macOS, not {sys.platform} {machine}")


def _compiler() -> list[str]:
    """The C compiler command: $CC, else the one Python was built with, else cc."""
    return shlex.split(os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc")


def native_library() -> Path:
    """The compiled library, built on first use into the user cache (atomically: temp file + rename)."""
    _, suffix = fmi_platform()
    include = sysconfig.get_paths()["include"]
    if not (Path(include) / "Python.h").is_file():
        raise NativeBuildError(f"Python's C headers are missing (no Python.h in {include}): install the Python "
                               "development package (e.g. python3-dev)")
    compiler = _compiler()
    extra = ("-undefined", "dynamic_lookup") if sys.platform == "darwin" else ()
    key = hashlib.sha256(SOURCE.read_bytes() + FMI_HEADER.read_bytes()
                         + repr((compiler, CFLAGS, extra)).encode()).hexdigest()[:16]
    target = cache_dir() / "native" / f"bear_fmi2-{key}{suffix}"
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=suffix)
    os.close(fd)
    command = [*compiler, *CFLAGS, *extra, f"-I{include}", f"-I{FMI_HEADER.parent}", str(SOURCE), "-o", tmp]
    try:
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise NativeBuildError(f"compiling the FMU library failed ({shlex.join(command[:1])}):\n{result.stderr}")
        os.replace(tmp, target)
    except FileNotFoundError as exc:
        raise NativeBuildError(f"no C compiler found ({compiler[0]}): set CC or install gcc/clang") from exc
    finally:
        Path(tmp).unlink(missing_ok=True)
    return target
