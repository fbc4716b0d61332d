"""gaitopt.model.dynamics against numeric Pinocchio: values, derivatives, MX use, the cache, bad input.

Every symbolic function is evaluated at seeded random states and compared with the numeric Pinocchio
algorithm of the same name to 1e-9 (relative, plus 1e-9 of the quantity's magnitude as absolute
slack). Models: the compass (sagittal-translation root), Pinocchio's sample humanoid (free-flyer,
quaternions), and example-robot-data's bolt and talos (free-flyer; talos is the large one, so each
model's functions are generated once per module and only a few frames are tested).

Every cache in this file lives under pytest's tmp directories (``cache_dir`` argument or
``GAITOPT_CACHE_DIR``), so tests share no state with each other or with the user's cache.
"""

from __future__ import annotations

import os
from pathlib import Path

import casadi as ca
import example_robot_data as erd
import numpy as np
import pinocchio as pin
import pytest

import gaitopt
from gaitopt import RobotError, load_model, symbolic_dynamics
from gaitopt import dynamics as gdyn

RTOL = 1e-9
N_STATES = 3

#: Frames tested per model: the feet plus a couple of others (talos: few, it is big).
FRAMES = {
    "compass": ["foot_a", "foot_b", "hip", "leg_b"],
    "humanoid": ["rleg_effector_body", "lleg_effector_body", "chest2_body", "rarm_effector_body"],
    "bolt": ["FL_FOOT", "FR_FOOT", "base_link"],
    "talos": ["left_sole_link", "right_sole_link", "torso_2_link"],
}


def close(actual, expected, rtol=RTOL):
    """assert_allclose with rtol and an absolute slack of rtol × the expected value's magnitude."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    scale = max(1.0, float(np.max(np.abs(expected)))) if expected.size else 1.0
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale)


def dm(x) -> np.ndarray:
    return np.asarray(ca.DM(x).full())


def vec(x) -> np.ndarray:
    return dm(x).ravel()


def build_model(name: str) -> pin.Model:
    if name == "compass":
        return gaitopt.load_robot("compass").model
    if name == "humanoid":
        return pin.buildSampleModelHumanoid()
    return erd.load(name).model  # example-robot-data 5: load(name) -> RobotWrapper


def random_states(model: pin.Model, seed: int, n: int = N_STATES):
    """``n`` seeded states (q, v, a, tau); q within finite bounds (quaternions normalized)."""
    pin.seed(seed)
    rng = np.random.default_rng(seed)
    lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    unbounded = ~np.isfinite(lo) | ~np.isfinite(hi) | (np.abs(lo) > 1e10) | (np.abs(hi) > 1e10)
    lo[unbounded], hi[unbounded] = -1.0, 1.0
    states = []
    for _ in range(n):
        q = pin.randomConfiguration(model, lo, hi)
        v, a, tau = (rng.standard_normal(model.nv) for _ in range(3))
        states.append((q, v, a, tau))
    return states


class Case:
    def __init__(self, name: str, cache_dir: Path):
        self.name = name
        self.model = build_model(name)
        self.data = self.model.createData()
        self.dyn = symbolic_dynamics(self.model, cache_dir)
        self.frames = FRAMES[name]
        self.states = random_states(self.model, seed=sum(map(ord, name)))

    @property
    def free_flyer(self) -> bool:
        return self.model.joints[1].shortname() == "JointModelFreeFlyer"


@pytest.fixture(scope="module", params=list(FRAMES), ids=list(FRAMES))
def case(request, tmp_path_factory) -> Case:
    return Case(request.param, tmp_path_factory.mktemp(f"cache_{request.param}"))


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    """Whatever a test does, a default cache goes to its own tmp dir, never ~/.cache."""
    monkeypatch.setenv("GAITOPT_CACHE_DIR", str(tmp_path / "env_cache"))


# --- values against numeric Pinocchio --------------------------------------------------------------


def test_model_functions_equal_pinocchio(case: Case):
    model, data, dyn = case.model, case.data, case.dyn
    assert (dyn.nq, dyn.nv) == (model.nq, model.nv)
    for q, v, a, tau in case.states:
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        close(dm(dyn.mass_matrix(q)), mass)
        close(vec(dyn.nonlinear_effects(q, v)), pin.nonLinearEffects(model, data, q, v))
        close(vec(dyn.rnea(q, v, a)), pin.rnea(model, data, q, v, a))
        close(vec(dyn.aba(q, v, tau)), pin.aba(model, data, q, v, tau))
        close(vec(dyn.com(q)), pin.centerOfMass(model, data, q, False))
        close(vec(dyn.integrate(q, v)), pin.integrate(model, q, v))
        q1 = case.states[-1][0]
        close(vec(dyn.difference(q, q1)), pin.difference(model, q, q1))


def test_model_functions_are_consistent(case: Case):
    """rnea(q, v, aba(q, v, tau)) = tau and M a + b = rnea: the functions agree with each other."""
    dyn = case.dyn
    for q, v, a, tau in case.states:
        close(vec(dyn.rnea(q, v, dyn.aba(q, v, tau))), tau, rtol=1e-8)
        close(vec(dyn.mass_matrix(q) @ a + dyn.nonlinear_effects(q, v)), vec(dyn.rnea(q, v, a)))


def test_frame_functions_equal_pinocchio(case: Case):
    model, data, dyn = case.model, case.data, case.dyn
    for frame in case.frames:
        fid = model.getFrameId(frame)
        placement, jacobian, drift = (
            dyn.frame_placement(frame),
            dyn.frame_jacobian(frame),
            dyn.frame_drift(frame),
        )
        assert jacobian.size_out(0) == (6, model.nv)
        for q, v, _, _ in case.states:
            pin.framesForwardKinematics(model, data, q)
            p, rot = placement(q)
            close(vec(p), data.oMf[fid].translation)
            close(dm(rot), data.oMf[fid].rotation)
            expected_j = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            close(dm(jacobian(q)), expected_j)
            pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
            expected_drift = pin.getFrameClassicalAcceleration(
                model, data, fid, pin.LOCAL_WORLD_ALIGNED
            ).vector
            close(vec(drift(q, v)), expected_drift)


def test_frame_jacobian_linear_rows_first_and_drift_is_derivative_of_jv(case: Case):
    """Independent of Pinocchio's frame routines: J's first 3 rows are d p/d t, and the drift is
    d/dt [J(q(t)) v] along q(t) = q ⊕ t v (constant v, i.e. zero joint acceleration)."""
    dyn = case.dyn
    frame = case.frames[0]
    placement, jacobian, drift = (
        dyn.frame_placement(frame),
        dyn.frame_jacobian(frame),
        dyn.frame_drift(frame),
    )
    q = ca.SX.sym("q", case.model.nq)
    v = ca.SX.sym("v", case.model.nv)
    t = ca.SX.sym("t")
    q_t = dyn.integrate(q, t * v)
    p_dot = ca.substitute(ca.jacobian(placement(q_t)[0], t), t, 0)
    jv_dot = ca.substitute(ca.jacobian(jacobian(q_t) @ v, t), t, 0)
    check = ca.Function("check", [q, v], [p_dot, jv_dot])
    for qn, vn, _, _ in case.states:
        p_dot_n, jv_dot_n = check(qn, vn)
        close(vec(p_dot_n), (dm(jacobian(qn)) @ vn)[:3])
        close(vec(jv_dot_n), vec(drift(qn, vn)))


# --- derivatives ------------------------------------------------------------------------------------


def test_aba_derivatives_equal_pinocchio(case: Case):
    """ca.jacobian of the symbolic aba equals pin.computeABADerivatives (dq in the tangent space:
    the derivative along q ⊕ δq, which is Pinocchio's convention on Lie groups)."""
    model, data, dyn = case.model, case.data, case.dyn
    q, dq = ca.SX.sym("q", model.nq), ca.SX.sym("dq", model.nv)
    v, tau = ca.SX.sym("v", model.nv), ca.SX.sym("tau", model.nv)
    ddq = dyn.aba(dyn.integrate(q, dq), v, tau)
    jacobians = [ca.jacobian(ddq, x) for x in (dq, v, tau)]
    jacobians = [ca.substitute(j, dq, ca.DM.zeros(model.nv)) for j in jacobians]
    derivatives = ca.Function("aba_derivatives", [q, v, tau], jacobians)
    for qn, vn, _, taun in case.states[:2]:
        d_dq, d_dv, d_dtau = (dm(j) for j in derivatives(qn, vn, taun))
        e_dq, e_dv, minv = pin.computeABADerivatives(model, data, qn, vn, taun)
        minv = np.triu(minv) + np.triu(minv, 1).T
        close(d_dq, e_dq, rtol=1e-8)
        close(d_dv, e_dv, rtol=1e-8)
        close(d_dtau, minv, rtol=1e-8)


# --- Lie-group operations ---------------------------------------------------------------------------


def same_configuration(model, q_a, q_b):
    """Equal up to the quaternion double cover: difference(q_a, q_b) = 0."""
    close(pin.difference(model, q_a, q_b), np.zeros(model.nv))


def test_integrate_difference_round_trip(case: Case):
    model, dyn = case.model, case.dyn
    rng = np.random.default_rng(7)
    for q0, _, _, _ in case.states:
        v = 0.3 * rng.standard_normal(
            model.nv
        )  # rotation angle well below pi: log is exp's inverse
        q1 = vec(dyn.integrate(q0, v))
        close(vec(dyn.difference(q0, q1)), v)
        if case.free_flyer:
            close(np.linalg.norm(q1[3:7]), 1.0)  # stays on the unit sphere
        q2 = case.states[-1][0]
        back = vec(dyn.integrate(q0, dyn.difference(q0, q2)))
        same_configuration(model, back, q2)
        close(vec(dyn.difference(q0, q0)), np.zeros(model.nv))


def test_free_flyer_models_are_lie_groups():
    """The free-flyer cases really exercise quaternions (nq = nv + 1)."""
    for name in ("humanoid", "bolt", "talos"):
        model = build_model(name)
        assert model.nq == model.nv + 1, name


# --- MX graphs ----------------------------------------------------------------------------------


def test_functions_work_in_mx_graphs(case: Case):
    """Called on MX (an Opti variable) the functions give the same numbers."""
    model, dyn = case.model, case.dyn
    q0, v0, a0, tau0 = case.states[0]
    opti = ca.Opti()
    q, v, tau = opti.variable(model.nq), opti.variable(model.nv), opti.parameter(model.nv)
    opti.set_initial(q, q0)
    opti.set_initial(v, v0)
    opti.set_value(tau, tau0)
    frame = case.frames[0]
    exprs = [
        dyn.mass_matrix(q),
        dyn.aba(q, v, tau),
        dyn.rnea(q, v, a0),
        dyn.integrate(q, v),
        dyn.frame_jacobian(frame)(q),
        dyn.frame_drift(frame)(q, v),
        dyn.frame_placement(frame)(q)[0],
    ]
    assert all(isinstance(e, ca.MX) for e in exprs)
    expected = [
        dyn.mass_matrix(q0),
        dyn.aba(q0, v0, tau0),
        dyn.rnea(q0, v0, a0),
        dyn.integrate(q0, v0),
        dyn.frame_jacobian(frame)(q0),
        dyn.frame_drift(frame)(q0, v0),
        dyn.frame_placement(frame)(q0)[0],
    ]
    for e, x in zip(exprs, expected, strict=True):
        close(np.atleast_1d(opti.value(e, opti.initial())).reshape(dm(x).shape), dm(x))


@pytest.mark.parametrize("name", ["compass", "bolt"])
def test_opti_solves_inverse_dynamics_through_aba(name, tmp_path):
    """An MX/IPOPT problem through the functions: find tau with aba(q, v, tau) = a → rnea's tau."""
    model = build_model(name)
    dyn = symbolic_dynamics(model, tmp_path)
    q0, v0, a0, _ = random_states(model, seed=3, n=1)[0]
    opti = ca.Opti()
    tau = opti.variable(model.nv)
    opti.subject_to(dyn.aba(q0, v0, tau) == a0)
    opti.minimize(ca.sumsqr(tau))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-12})
    sol = opti.solve()
    close(sol.value(tau), pin.rnea(model, model.createData(), q0, v0, a0), rtol=1e-7)


# --- cache ----------------------------------------------------------------------------------------


def cache_files(root: Path) -> dict[Path, int]:
    return {p: p.stat().st_mtime_ns for p in sorted(Path(root).rglob("*")) if p.is_file()}


@pytest.fixture
def compass_model():
    return gaitopt.load_robot("compass").model


def forbid_generation(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the cache should have made generation unnecessary")

    for backend in (gdyn._NativeBackend, gdyn._PinocchioCasadiBackend):
        monkeypatch.setattr(backend, "model_functions", refuse)
        monkeypatch.setattr(backend, "frame_functions", refuse)


def count_generation(monkeypatch) -> dict[str, int]:
    calls = {"model": 0, "frame": 0}
    for backend in (gdyn._NativeBackend, gdyn._PinocchioCasadiBackend):
        original_model, original_frame = backend.model_functions, backend.frame_functions

        def model_functions(self, serialized, _orig=original_model):
            calls["model"] += 1
            return _orig(self, serialized)

        def frame_functions(self, serialized, frame, _orig=original_frame):
            calls["frame"] += 1
            return _orig(self, serialized, frame)

        monkeypatch.setattr(backend, "model_functions", model_functions)
        monkeypatch.setattr(backend, "frame_functions", frame_functions)
    return calls


def test_second_load_generates_nothing(compass_model, tmp_path, monkeypatch):
    first = symbolic_dynamics(compass_model, tmp_path)
    first.frame_jacobian("foot_a")
    before = cache_files(tmp_path)
    names = {p.name for p in before}
    assert {f"model.{n}.casadi" for n in gdyn.MODEL_FUNCTIONS} <= names
    assert sum(n.endswith(".jacobian.casadi") for n in names) == 1

    forbid_generation(monkeypatch)
    second = symbolic_dynamics(compass_model, tmp_path)
    q, v, _, tau = random_states(compass_model, seed=11, n=1)[0]
    close(vec(second.aba(q, v, tau)), vec(first.aba(q, v, tau)))
    close(dm(second.frame_jacobian("foot_a")(q)), dm(first.frame_jacobian("foot_a")(q)))
    assert cache_files(tmp_path) == before  # nothing written, nothing rewritten
    with pytest.raises(AssertionError, match="generation unnecessary"):
        second.frame_jacobian("foot_b")  # not cached yet: would have to generate


def test_environment_variable_sets_default_cache(compass_model, tmp_path, monkeypatch):
    monkeypatch.setenv("GAITOPT_CACHE_DIR", str(tmp_path / "from_env"))
    symbolic_dynamics(compass_model)
    assert any((tmp_path / "from_env" / "dynamics").rglob("model.aba.casadi"))


@pytest.mark.parametrize("damage", ["garbage", "truncated", "empty", "missing"])
def test_corrupted_cache_file_is_regenerated(damage, compass_model, tmp_path, monkeypatch):
    symbolic_dynamics(compass_model, tmp_path)
    (path,) = tmp_path.rglob("model.aba.casadi")
    good = path.read_text()
    if damage == "garbage":
        path.write_text("this is not a serialized casadi Function")
    elif damage == "truncated":
        path.write_text(good[: len(good) // 2])
    elif damage == "empty":
        path.write_text("")
    else:
        path.unlink()

    calls = count_generation(monkeypatch)
    dyn = symbolic_dynamics(compass_model, tmp_path)
    assert calls["model"] == 1
    assert not dyn.aba.is_null()
    q, v, _, tau = random_states(compass_model, seed=5, n=1)[0]
    close(vec(dyn.aba(q, v, tau)), pin.aba(compass_model, compass_model.createData(), q, v, tau))
    assert path.read_text() == good  # the repaired entry is stored again
    assert not list(tmp_path.rglob("*.tmp"))


def test_corrupted_frame_cache_file_is_regenerated(compass_model, tmp_path, monkeypatch):
    symbolic_dynamics(compass_model, tmp_path).frame_drift("foot_b")
    (path,) = tmp_path.rglob("*.drift.casadi")
    path.write_text("garbage")
    calls = count_generation(monkeypatch)
    dyn = symbolic_dynamics(compass_model, tmp_path)
    q, v, _, _ = random_states(compass_model, seed=6, n=1)[0]
    data = compass_model.createData()
    pin.forwardKinematics(compass_model, data, q, v, np.zeros(compass_model.nv))
    fid = compass_model.getFrameId("foot_b")
    expected = pin.getFrameClassicalAcceleration(
        compass_model, data, fid, pin.LOCAL_WORLD_ALIGNED
    ).vector
    close(vec(dyn.frame_drift("foot_b")(q, v)), expected)
    assert calls == {"model": 0, "frame": 1}


def test_changed_model_gets_a_different_key(compass_model, tmp_path):
    def key_dirs():
        return {p.name for p in (tmp_path / "dynamics").iterdir()}

    symbolic_dynamics(compass_model, tmp_path)
    (key,) = key_dirs()
    symbolic_dynamics(gaitopt.load_robot("compass").model, tmp_path)  # same content, same key
    assert key_dirs() == {key}

    heavier = gaitopt.load_robot("compass", leg_mass=4.0).model
    symbolic_dynamics(heavier, tmp_path)
    edited = compass_model.copy()
    edited.inertias[3] = pin.Inertia.FromSphere(2.0, 0.1)  # leg_b only, in place
    dyn = symbolic_dynamics(edited, tmp_path)
    assert len(key_dirs()) == 3
    q, v, _, tau = random_states(edited, seed=8, n=1)[0]
    close(vec(dyn.aba(q, v, tau)), pin.aba(edited, edited.createData(), q, v, tau))


def test_use_cache_false_writes_nothing(compass_model, tmp_path, monkeypatch):
    monkeypatch.setenv("GAITOPT_CACHE_DIR", str(tmp_path / "env"))
    explicit = tmp_path / "explicit"
    for args in ((), (explicit,)):
        dyn = symbolic_dynamics(compass_model, *args, use_cache=False)
        dyn.frame_jacobian("foot_a")
        dyn.frame_drift("foot_b")
    assert not any(p.is_file() for p in tmp_path.rglob("*"))

    # and it does not read a cache either
    symbolic_dynamics(compass_model, explicit)
    calls = count_generation(monkeypatch)
    symbolic_dynamics(compass_model, explicit, use_cache=False)
    assert calls["model"] == 1


# --- bad input ------------------------------------------------------------------------------------


def test_missing_urdf_path(tmp_path):
    missing = tmp_path / "nowhere" / "robot.urdf"
    with pytest.raises(RobotError, match="not found") as info:
        load_model(missing)
    assert str(missing) in str(info.value)


MALFORMED = {
    # broken XML: the message must say what is wrong (the parser's diagnosis), not an internal error
    "unclosed_tag": ('<robot name="x"><link name="a"></robot>', ("mismatch", "line 1")),
    "empty_file": ("", ("empty",)),
    # well-formed XML, broken URDF: the message must name the missing link
    "missing_child_link": (
        '<robot name="x"><link name="a"/><joint name="j" type="revolute"><parent link="a"/>'
        '<child link="ghost_link"/><axis xyz="0 1 0"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
        ("ghost_link",),
    ),
}


@pytest.mark.parametrize("kind", list(MALFORMED))
def test_malformed_urdf_text(kind, tmp_path):
    text, clues = MALFORMED[kind]
    path = tmp_path / f"{kind}.urdf"
    path.write_text(text)
    with pytest.raises(RobotError) as info:
        load_model(path, "sagittal")
    message = str(info.value)
    assert str(path) in message or "URDF" in message
    diagnosis = message.replace(str(path), "<path>").lower()  # the file name must not count
    assert any(clue in diagnosis for clue in clues), message


def test_unknown_frame_lists_the_frames(compass_model, tmp_path):
    dyn = symbolic_dynamics(compass_model, tmp_path)
    with pytest.raises(KeyError) as info:
        dyn.frame_jacobian("nose")
    message = info.value.args[0]
    assert "nose" in message
    for frame in ("foot_a", "foot_b", "hip", "leg_a"):
        assert frame in message
    assert not list(tmp_path.rglob("frame*"))


def test_unknown_root_joint():
    urdf = gaitopt.load_robot("compass").description.urdf
    with pytest.raises(RobotError, match="hovercraft") as info:
        load_model(urdf, root_joint="hovercraft")
    for kind in ("fixed", "sagittal", "free-flyer"):
        assert kind in str(info.value)


def test_unknown_backend(compass_model, tmp_path):
    with pytest.raises(ValueError, match="'cuda'") as info:
        symbolic_dynamics(compass_model, tmp_path, backend="cuda")
    assert "native" in str(info.value)


def test_unavailable_backend_says_why(compass_model, tmp_path):
    try:
        import pinocchio.casadi  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("pinocchio.casadi is installed here")
    with pytest.raises(ImportError, match="pinocchio.casadi"):
        symbolic_dynamics(compass_model, tmp_path, backend="pinocchio.casadi")


@pytest.mark.parametrize("thing", ["robot_wrapper", "path", "data"])
def test_not_a_pinocchio_model(thing, tmp_path):
    wrapper = erd.load("bolt")
    value = {
        "robot_wrapper": wrapper,
        "path": str(gaitopt.load_robot("compass").description.urdf),
        "data": wrapper.data,
    }[thing]
    with pytest.raises(TypeError, match="pinocchio.Model") as info:
        symbolic_dynamics(value, tmp_path)
    assert type(value).__name__ in str(info.value)
    assert not any(p.is_file() for p in tmp_path.rglob("*"))


def test_explicit_native_backend(compass_model, tmp_path):
    dyn = symbolic_dynamics(compass_model, tmp_path, backend="native")
    assert dyn.backend == "native"
    q, v, _, tau = random_states(compass_model, seed=9, n=1)[0]
    close(vec(dyn.aba(q, v, tau)), pin.aba(compass_model, compass_model.createData(), q, v, tau))


def test_no_cache_written_outside_tmp(tmp_path):
    """Sanity of this file's isolation: the autouse fixture points the default cache at tmp."""
    assert os.environ["GAITOPT_CACHE_DIR"].startswith(str(tmp_path))


def test_compiled_functions_equal_the_symbolic_ones(compass_model, tmp_path):
    """Generated C, compiled by the system compiler, computes what the SX function computes."""
    from gaitopt.model.codegen import compiled

    dyn = symbolic_dynamics(compass_model, tmp_path)
    fast_aba = compiled(dyn.aba, tmp_path)
    fast_jac = compiled(dyn.frame_jacobian("foot_a"), tmp_path)
    for q, v, _, tau in random_states(compass_model, seed=3, n=3):
        close(
            vec(fast_aba(q, v, tau)), pin.aba(compass_model, compass_model.createData(), q, v, tau)
        )
        close(dm(fast_jac(q)), dm(dyn.frame_jacobian("foot_a")(q)))
    # built once: a second call loads the same library
    libraries = sorted(p.name for p in tmp_path.rglob("*.so"))
    compiled(dyn.aba, tmp_path)
    assert sorted(p.name for p in tmp_path.rglob("*.so")) == libraries
