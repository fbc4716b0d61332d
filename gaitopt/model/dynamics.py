"""Symbolic rigid-body dynamics of any Pinocchio model, as CasADi functions.

Why: every gait rests on exact dynamics with exact derivatives. Pinocchio's algorithms are C++
templates on the scalar type; instantiated on ``casadi::SX`` they give symbolic expressions of the real
algorithms (not a re-implementation). PyPI's ``pin`` wheels lack ``pinocchio.casadi``, so gaitopt
ships its own compiled instantiation (``gaitopt._pinocchio_casadi``) and uses ``pinocchio.casadi``
directly when a conda build provides it. Either way the result is plain ``casadi.Function`` objects,
usable in SX and MX (Opti) graphs alike.

Generated functions are cached on disk, keyed by the model's serialized content and the library
versions, so a second run generates nothing.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import pinocchio as pin

MODEL_FUNCTIONS = (
    "mass_matrix",
    "nonlinear_effects",
    "rnea",
    "aba",
    "com",
    "integrate",
    "difference",
)
FRAME_FUNCTIONS = ("placement", "jacobian", "drift")

#: Bumped whenever the generated functions change meaning, so old cache entries are not reused.
CACHE_FORMAT = 2


def default_cache_dir() -> Path:
    """``$GAITOPT_CACHE_DIR``, else ``$XDG_CACHE_HOME/gaitopt``, else ``~/.cache/gaitopt``."""
    if env := os.environ.get("GAITOPT_CACHE_DIR"):
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "gaitopt"


class _NativeBackend:
    """Our compiled instantiation of Pinocchio on casadi::SX (serialized Functions out)."""

    name = "native"

    def __init__(self) -> None:
        try:
            import gaitopt._pinocchio_casadi as native
        except ModuleNotFoundError as exc:
            here = Path(__file__).resolve().parents[1]  # gaitopt/
            raise ImportError(
                f"gaitopt's compiled module is missing from {here}: this looks like the source tree, "
                "not an installed gaitopt. Install it (pip install . , or pip install -e . to "
                "develop) and run from another directory, or conda-install pinocchio with casadi."
            ) from exc

        built = (native.pinocchio_version, native.casadi_version)
        running = (pin.__version__, ca.__version__)
        if built != running:
            raise ImportError(
                f"gaitopt's compiled dynamics were built against pinocchio {built[0]} and "
                f"casadi {built[1]}, but pinocchio {running[0]} and casadi {running[1]} are "
                "installed. Reinstall gaitopt (pip install --force-reinstall --no-deps .) or "
                f"install pin=={built[0]} casadi=={built[1]}."
            )
        self._native = native

    def model_functions(self, serialized: str) -> dict[str, str]:
        return dict(self._native.model_functions(serialized))

    def frame_functions(self, serialized: str, frame: str) -> dict[str, str]:
        return dict(self._native.frame_functions(serialized, frame))


class _PinocchioCasadiBackend:
    """``pinocchio.casadi`` (conda builds); produces the same Functions, serialized."""

    name = "pinocchio.casadi"

    def __init__(self) -> None:
        import pinocchio.casadi as cpin

        self._cpin = cpin

    def _ad(self, serialized: str):
        model = pin.Model()
        model.loadFromString(serialized)
        ad_model = self._cpin.Model(model)
        return model, ad_model, ad_model.createData()

    def model_functions(self, serialized: str) -> dict[str, str]:
        cpin = self._cpin
        model, m, d = self._ad(serialized)
        q, q1 = ca.SX.sym("q", model.nq), ca.SX.sym("q1", model.nq)
        v, a, tau = (ca.SX.sym(n, model.nv) for n in ("v", "a", "tau"))
        mass = cpin.crba(m, d, q)
        mass = ca.triu(mass) + ca.triu(mass, False).T
        out = {
            "mass_matrix": ca.Function("mass_matrix", [q], [mass], ["q"], ["M"]),
            "nonlinear_effects": ca.Function(
                "nonlinear_effects", [q, v], [cpin.nonLinearEffects(m, d, q, v)], ["q", "v"], ["b"]
            ),
            "rnea": ca.Function(
                "rnea", [q, v, a], [cpin.rnea(m, d, q, v, a)], ["q", "v", "a"], ["tau"]
            ),
            "aba": ca.Function(
                "aba", [q, v, tau], [cpin.aba(m, d, q, v, tau)], ["q", "v", "tau"], ["a"]
            ),
            "com": ca.Function("com", [q], [cpin.centerOfMass(m, d, q, False)], ["q"], ["com"]),
            "integrate": ca.Function(
                "integrate", [q, v], [cpin.integrate(m, q, v)], ["q", "v"], ["q_next"]
            ),
            "difference": ca.Function(
                "difference", [q, q1], [cpin.difference(m, q, q1)], ["q0", "q1"], ["v"]
            ),
        }
        return {k: f.serialize() for k, f in out.items()}

    def frame_functions(self, serialized: str, frame: str) -> dict[str, str]:
        cpin = self._cpin
        model, m, d = self._ad(serialized)
        fid = model.getFrameId(frame)
        q, v = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nv)
        tag = f"frame_{fid}"
        cpin.framesForwardKinematics(m, d, q)
        placement = d.oMf[fid]
        jac = cpin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)
        cpin.forwardKinematics(m, d, q, v, ca.SX.zeros(model.nv))
        drift = cpin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED).vector
        out = {
            "placement": ca.Function(
                f"{tag}_placement",
                [q],
                [placement.translation, placement.rotation],
                ["q"],
                ["p", "R"],
            ),
            "jacobian": ca.Function(f"{tag}_jacobian", [q], [jac], ["q"], ["J"]),
            "drift": ca.Function(f"{tag}_drift", [q, v], [drift], ["q", "v"], ["drift"]),
        }
        return {k: f.serialize() for k, f in out.items()}


def _backend(preference: str):
    """The first usable backend; ``preference`` is 'auto', 'native' or 'pinocchio.casadi'."""
    order = {
        "auto": (_PinocchioCasadiBackend, _NativeBackend),
        "native": (_NativeBackend,),
        "pinocchio.casadi": (_PinocchioCasadiBackend,),
    }
    if preference not in order:
        raise ValueError(
            f"unknown dynamics backend {preference!r}; choose 'auto', 'native' or 'pinocchio.casadi'"
        )
    errors = []
    for cls in order[preference]:
        try:
            return cls()
        except ImportError as exc:
            errors.append(f"{cls.name}: {exc}")
    raise ImportError("no symbolic dynamics backend is usable:\n  " + "\n  ".join(errors))


class _FunctionCache:
    """Serialized casadi Functions on disk, one file each; unreadable entries are regenerated."""

    def __init__(self, root: Path | None, key: str) -> None:
        self.dir = None if root is None else Path(root) / "dynamics" / key

    def get(self, names: tuple[str, ...], tag: str, generate: Callable[[], dict[str, str]]):
        """Functions ``names`` under ``tag``: loaded from disk, else generated and stored."""
        loaded = self._load(names, tag)
        if loaded is not None:
            return loaded
        serialized = generate()
        self._store(serialized, tag)
        return {name: ca.Function.deserialize(serialized[name]) for name in names}

    def _path(self, tag: str, name: str) -> Path:
        assert self.dir is not None
        return self.dir / f"{tag}.{name}.casadi"

    def _load(self, names, tag):
        if self.dir is None:
            return None
        try:
            loaded = {n: ca.Function.deserialize(self._path(tag, n).read_text()) for n in names}
        except Exception:  # missing, truncated or foreign: regenerate
            return None
        # An empty file deserializes to a null Function rather than failing.
        return None if any(f.is_null() for f in loaded.values()) else loaded

    def _store(self, serialized: dict[str, str], tag: str) -> None:
        if self.dir is None:
            return
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            for name, text in serialized.items():
                # Write then rename: a reader never sees half a file, even if we are killed.
                fd, tmp = tempfile.mkstemp(dir=self.dir, suffix=".tmp")
                try:
                    with os.fdopen(fd, "w") as fh:
                        fh.write(text)
                    os.replace(tmp, self._path(tag, name))
                finally:
                    if os.path.exists(tmp):
                        os.unlink(tmp)
        except OSError:
            pass  # a read-only or full cache only costs regeneration time


class SymbolicDynamics:
    """CasADi functions of one Pinocchio model.

    Attributes (``casadi.Function``): ``mass_matrix(q)``, ``nonlinear_effects(q, v)``,
    ``rnea(q, v, a)``, ``aba(q, v, tau)``, ``com(q)``, ``integrate(q, v)``, ``difference(q0, q1)``.
    Frame functions are made on demand: :meth:`frame_placement`, :meth:`frame_jacobian`,
    :meth:`frame_drift`.
    """

    mass_matrix: ca.Function
    nonlinear_effects: ca.Function
    rnea: ca.Function
    aba: ca.Function
    com: ca.Function
    integrate: ca.Function
    difference: ca.Function

    def __init__(
        self,
        model: pin.Model,
        cache_dir: str | os.PathLike | None = None,
        *,
        use_cache: bool = True,
        backend: str = "auto",
    ) -> None:
        if not isinstance(model, pin.Model):
            raise TypeError(
                f"symbolic_dynamics expects a pinocchio.Model, got {type(model).__name__}; "
                "load one with gaitopt.load_model(urdf_path, root_joint=...)"
            )
        self.model = model
        self._serialized = model.saveToString()
        self._backend = _backend(backend)
        self.backend = self._backend.name
        key = hashlib.sha256(
            f"{CACHE_FORMAT}|{pin.__version__}|{ca.__version__}|{self.backend}|".encode()
            + self._serialized.encode()
        ).hexdigest()[:32]
        root = (Path(cache_dir) if cache_dir else default_cache_dir()) if use_cache else None
        self._cache = _FunctionCache(root, key)
        self._frames: dict[str, dict[str, ca.Function]] = {}
        functions = self._cache.get(
            MODEL_FUNCTIONS, "model", lambda: self._backend.model_functions(self._serialized)
        )
        for name, function in functions.items():
            setattr(self, name, function)

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    def _frame(self, name: str) -> dict[str, ca.Function]:
        if name not in self._frames:
            if not self.model.existFrame(name):
                known = ", ".join(f.name for f in self.model.frames)
                raise KeyError(f"unknown frame {name!r}; the model's frames are: {known}")
            fid = self.model.getFrameId(name)
            self._frames[name] = self._cache.get(
                FRAME_FUNCTIONS,
                f"frame{fid}",
                lambda: self._backend.frame_functions(self._serialized, name),
            )
        return self._frames[name]

    def frame_placement(self, name: str) -> ca.Function:
        """``(q) -> (p, R)``: the frame's position (3) and rotation (3×3) in the world."""
        return self._frame(name)["placement"]

    def frame_jacobian(self, name: str) -> ca.Function:
        """``(q) -> J`` (6×nv), world-aligned at the frame origin, linear rows first."""
        return self._frame(name)["jacobian"]

    def frame_drift(self, name: str) -> ca.Function:
        """``(q, v) -> J̇v`` (6): the frame's classical acceleration at zero joint acceleration."""
        return self._frame(name)["drift"]


def symbolic_dynamics(
    model: pin.Model,
    cache_dir: str | os.PathLike | None = None,
    *,
    use_cache: bool = True,
    backend: str = "auto",
) -> SymbolicDynamics:
    """CasADi functions of ``model``'s rigid-body dynamics (see :class:`SymbolicDynamics`)."""
    return SymbolicDynamics(model, cache_dir, use_cache=use_cache, backend=backend)
