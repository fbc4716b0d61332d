"""Lazy package exports and the old module names, so that code written before a move still runs.

Why lazy exports: a package's ``__init__`` names its public API (``from gaitopt.library import
Library``) without importing what it does not need yet — reading a gait file or a library must
work without CasADi or the compiled module, and importing a subpackage must not pull in the layers
above it.

Why aliases instead of stub files: the package was reorganised into layers (``gaitopt/model``,
``problem``, ``results``, ``solving``, ``library``, ``sweeps``, ``cli``). Modules that moved keep
their old import paths (``gaitopt.robot``, ``gaitopt.solver``, ...) through one import hook that
hands out the module at its new home, so the tree shows only the new layout and the old path is the
very same module object (monkeypatching it patches the real one).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from collections.abc import Callable, Iterable

#: Old module path -> new module path (see docs/architecture.md).
MOVED: dict[str, str] = {
    "gaitopt.robot": "gaitopt.model.robot",
    "gaitopt.configuration": "gaitopt.model.configuration",
    "gaitopt.dynamics": "gaitopt.model.dynamics",
    "gaitopt.codegen": "gaitopt.model.codegen",
    "gaitopt.kinematics": "gaitopt.model.kinematics",
    "gaitopt.transcription": "gaitopt.problem.transcription",
    "gaitopt.costs": "gaitopt.problem.costs",
    "gaitopt.guess": "gaitopt.problem.guess",
    "gaitopt.gait": "gaitopt.results.gait",
    "gaitopt.verify": "gaitopt.results.verify",
    "gaitopt.metrics": "gaitopt.results.metrics",
    "gaitopt.solver": "gaitopt.solving.solver",
    "gaitopt.mesh": "gaitopt.solving.mesh",
    "gaitopt.stride": "gaitopt.solving.stride",
    "gaitopt.sweep": "gaitopt.sweeps",
    "gaitopt.stride_sweep": "gaitopt.sweeps.strides",
    "gaitopt.library_cli": "gaitopt.cli.library",
    "gaitopt.styles.cli": "gaitopt.cli.styles",
    "gaitopt.study.cli": "gaitopt.cli.study",
}


def lazy_exports(
    package: str, names: dict[str, str], fallback: Iterable[str] = ()
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for a package: ``names`` maps a public name to the
    submodule (relative to ``package``) that defines it; ``fallback`` lists submodules searched
    for any other name (what a module that became this package used to hold)."""

    def __getattr__(name: str) -> object:
        if name in names:
            return getattr(importlib.import_module(f"{package}.{names[name]}"), name)
        for module in fallback:
            found = importlib.import_module(f"{package}.{module}")
            if hasattr(found, name):
                return getattr(found, name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *names})

    return __getattr__, __dir__


class _MovedModules(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports of a moved module's old path return the module at its new path."""

    def find_spec(self, fullname, path=None, target=None):  # noqa: D102 - importlib's hook
        if fullname not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec):  # noqa: D102
        module = importlib.import_module(MOVED[spec.name])
        spec.loader_state = module.__spec__  # importlib is about to replace it by this spec
        return module

    def exec_module(self, module) -> None:  # noqa: D102
        # Already executed at its new path: give it back its own spec (name, file, search path).
        module.__spec__ = module.__spec__.loader_state


def install() -> None:
    """Make the old module paths importable (idempotent)."""
    if not any(isinstance(finder, _MovedModules) for finder in sys.meta_path):
        sys.meta_path.append(_MovedModules())
