"""Compiled CasADi functions: C code generation plus the system C compiler, cached on disk.

Why: a symbolic function evaluated from Python pays CasADi's interpreter and call overhead (tens of
microseconds for a walker's ABA). Generated C, compiled with ``-O2``, runs close to numeric
Pinocchio — inside a ``map`` over many points, for instance. Use it for numeric evaluation and in
MX graphs; SX graphs need the symbolic function itself (a compiled one cannot be inlined).

    fast_aba = compiled(gaitopt.symbolic_dynamics(model).aba)
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from gaitopt.model.dynamics import default_cache_dir


def compiler() -> str:
    """The C compiler to use: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the PATH."""
    for candidate in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if candidate and shutil.which(candidate):
            return candidate
    raise RuntimeError(
        "no C compiler found (tried $CC, cc, gcc, clang); install one (e.g. apt-get install gcc) "
        "or use the symbolic function as it is"
    )


def compiled(
    function: ca.Function, cache_dir: str | os.PathLike | None = None, flags: str = "-O2"
) -> ca.Function:
    """``function`` as generated C compiled into a shared library (built once, then loaded)."""
    key = hashlib.sha256((function.serialize() + flags + ca.__version__).encode()).hexdigest()[:24]
    directory = Path(cache_dir) if cache_dir else default_cache_dir() / "compiled"
    directory.mkdir(parents=True, exist_ok=True)
    library = directory / f"{function.name()}_{key}.so"
    if not library.exists():
        _build(function, library, flags)
    return ca.external(function.name(), str(library))


def _build(function: ca.Function, library: Path, flags: str) -> None:
    with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
        source = Path(tmp) / f"{function.name()}.c"
        generator = ca.CodeGenerator(source.name, {"with_header": False})
        generator.add(function)
        generator.generate(str(source.parent) + os.sep)
        partial = Path(tmp) / library.name
        command = [compiler(), *flags.split(), "-shared", "-fPIC", str(source), "-o", str(partial)]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise RuntimeError(f"compiling {function.name()} failed:\n{result.stderr[-2000:]}")
        os.replace(partial, library)  # atomic: a concurrent reader sees all or nothing
