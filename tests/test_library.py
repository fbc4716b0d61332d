"""The gait library: round trips, uniqueness, queries, foreign files, crashes and parallel writers."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from library_fixtures import compass_gait

from gaitopt.library.store import METRICS, Library, LibraryError, point_key
from gaitopt.model.robot import load_robot
from gaitopt.results.gait import ARRAYS, GaitSpec
from gaitopt.results.metrics import gait_metrics

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(TESTS)])}


@pytest.fixture(scope="module")
def compass():
    return load_robot("compass")


@pytest.fixture
def lib(tmp_path, compass):
    with Library(tmp_path / "gaits.db", create=True) as library:
        yield library


def test_round_trip(lib, compass):
    gait = compass_gait(step_length=0.45, objective=2.5)
    gid = lib.add(gait, compass)
    (entry,) = lib.query()
    assert entry.id == gid
    assert entry.spec == gait.spec
    assert entry.summary == json.loads(json.dumps(gait.summary()))
    assert entry.metrics == gait_metrics(gait, compass)
    assert entry.cost == 2.5 and entry.success
    back = entry.gait()
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(back, name), getattr(gait, name), err_msg=name)
    assert back.spec == gait.spec
    assert back.coordinate_names == gait.coordinate_names
    assert back.verification == gait.verification
    assert lib.get(gid) == entry


def test_a_writer_derives_columns_the_store_keeps_and_reads_back(tmp_path, compass):
    """``derive`` is how layers above the store add numbers per gait (a sweep: the style
    descriptors); the store makes a column per value, once, for single gaits and both steps of
    a stride alike, and a failing derive never costs the gait."""
    from types import SimpleNamespace

    def derive(gait, robot):
        if gait.spec.step_length > 0.6:
            raise ValueError("cannot describe this one")
        return {"double_length": 2 * gait.spec.step_length, "robot_mass": robot.total_mass}

    with Library(tmp_path / "derived.sqlite", create=True, derive=derive) as library:
        one = library.get(library.add(compass_gait(step_length=0.45), compass))
        a, b = compass_gait(step_length=0.5), compass_gait(step_length=0.5)
        stride = SimpleNamespace(
            steps=(a, b), verification={}, turning=0.1, success=True, heading_change=0.2,
            verified=True,
        )  # fmt: skip
        ids = library.add_stride(stride, compass)
        far = library.get(library.add(compass_gait(step_length=0.7), compass))
        assert one.descriptors == {"double_length": 0.9, "robot_mass": compass.total_mass}
        assert [library.get(i).descriptors["double_length"] for i in ids] == [1.0, 1.0]
        assert all(np.isnan(v) for v in far.descriptors.values())  # stored without them
        assert len(library.query(double_length=(0.95, 1.05))) == 2  # a column like any other
    with Library(tmp_path / "derived.sqlite") as reader:  # a reader needs no derive
        assert reader.get(one.id).descriptors["double_length"] == 0.9


def test_readding_is_a_no_op(lib, compass):
    gait = compass_gait()
    first = lib.add(gait, compass)
    assert lib.add(gait, compass) == first
    assert lib.add(compass_gait(objective=9.0), compass) == first  # same point, same branch
    assert len(lib) == 1 and lib.get(first).cost == 1.0
    second = lib.add(compass_gait(objective=0.5), compass, branch=1)
    assert second != first and len(lib) == 2
    replaced = lib.add(compass_gait(objective=0.25), compass, branch=1, replace=True)
    assert len(lib) == 2 and lib.get(replaced).cost == 0.25
    with pytest.raises(KeyError):
        lib.get(second)


def test_robot_is_loaded_from_the_spec(lib, compass):
    gait = compass_gait()
    entry = lib.get(lib.add(gait))
    assert entry.metrics == gait_metrics(gait, compass)


def test_has_and_points_done(lib, compass):
    spec = compass_gait().spec
    assert not lib.has(spec)
    lib.add(compass_gait(), compass)
    assert lib.has(spec) and not lib.has(spec, branch=1)
    assert lib.points_done() == {point_key(spec)}
    assert lib.has(point_key(spec))


def test_point_key_is_canonical():
    a = GaitSpec(robot="compass", step_length=1, cost={"effort": 1, "work": 0}, friction=1)
    b = GaitSpec(robot="compass", step_length=1.0, cost={"effort": 1.0}, friction=1.0)
    assert point_key(a) == point_key(b)
    assert point_key(a) != point_key(GaitSpec(robot="compass", step_length=1.0, intervals=11))


def _fill(lib, compass):
    """Gaits over step lengths 0.2 .. 0.8 and two costs; the 0.4 effort solve failed."""
    for length in (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8):
        for cost in ("effort", "work"):
            gait = compass_gait(
                step_length=length,
                cost={cost: 1.0},
                success=not (length == 0.4 and cost == "effort"),
            )
            lib.add(gait, compass)


def test_query_filters(lib, compass):
    _fill(lib, compass)
    found = lib.query(cost="effort", step_length=(0.3, 0.6), success=True, robot="compass")
    assert [e.spec.step_length for e in found] == [0.3, 0.5, 0.6]
    assert all(e.spec.cost_name == "effort" and e.success for e in found)
    assert len(lib.query(step_length=(0.65, None))) == 4
    assert len(lib.query(cost=["effort", "work"], success=False)) == 1
    assert len(lib.query(robot="five_link")) == 0
    fast = lib.query(speed=(1.0, None), cost="work")  # a metric column: speed = L / 0.6
    assert [e.spec.step_length for e in fast] == [0.6, 0.7, 0.8]
    longest = lib.query(order_by="-step_length", limit=2, cost="work")
    assert [e.spec.step_length for e in longest] == [0.8, 0.7]
    assert len(lib.query(cost_weights={"work": 1})) == 7


def test_unknown_filter_lists_valid_ones(lib):
    with pytest.raises(LibraryError, match="unknown library field 'stride'.*step_length"):
        lib.query(stride=0.5)
    with pytest.raises(LibraryError, match="range"):
        lib.query(step_length=(0.1, 0.2, 0.3))


def test_lowest_is_the_cheapest_verified_branch(lib, compass):
    branches = [(3.0, True, True), (1.0, True, True), (0.5, False, False), (0.8, True, False)]
    for branch, (cost, ok, verified) in enumerate(branches):
        gait = compass_gait(objective=cost, success=ok)
        gait.verification = {"verified": verified}
        lib.add(gait, compass, branch=branch)
    point = compass_gait().spec
    assert lib.lowest(point).cost == 1.0 and lib.lowest(point).branch == 1
    assert lib.lowest(point, verified=False).cost == 0.8  # successful, not verified
    assert lib.lowest(point, successful=False).cost == 0.5
    assert lib.lowest(GaitSpec(robot="compass", step_length=0.9)) is None
    assert [e.branch for e in lib.query(verified=True)] == [0, 1]


def test_reopen_keeps_everything(tmp_path, compass):
    path = tmp_path / "lib.gaits"
    with Library(path, create=True) as lib:
        _fill(lib, compass)
    with Library(path) as lib:
        assert len(lib) == 14
        assert lib.query(step_length=0.5, cost="work")[0].gait().spec.step_length == 0.5
    with pytest.raises(LibraryError, match="closed"):
        len(lib)


def test_missing_file_without_create(tmp_path):
    path = tmp_path / "nothing.db"
    with pytest.raises(LibraryError, match=f"no gait library at {path}"):
        Library(path)
    assert not path.exists()


def test_foreign_files_are_refused(tmp_path):
    text = tmp_path / "notes.db"
    text.write_text("not a database at all, just some notes\n")
    with pytest.raises(LibraryError, match=f"{text} is not a gait library: not an SQLite"):
        Library(text, create=True)

    foreign = tmp_path / "other.sqlite"
    with sqlite3.connect(foreign) as conn:
        conn.execute("CREATE TABLE customers (name TEXT)")
    conn.close()
    with pytest.raises(
        LibraryError, match=f"{foreign} is an SQLite database but not a gait library"
    ):
        Library(foreign, create=True)
    with sqlite3.connect(foreign) as conn:  # untouched: still only the foreign table
        assert [r[0] for r in conn.execute("SELECT name FROM sqlite_master")] == ["customers"]
    conn.close()

    empty = tmp_path / "empty.sqlite"
    sqlite3.connect(empty).close()
    with pytest.raises(LibraryError, match="empty SQLite database"):
        Library(empty)


def test_corrupt_file_is_refused(tmp_path, compass):
    path = tmp_path / "lib.db"
    with Library(path, create=True) as lib:
        lib.add(compass_gait(), compass)
    data = bytearray(path.read_bytes())
    data[16:] = b"\xff" * (len(data) - 16)  # keep the header, destroy the rest
    path.write_bytes(bytes(data))
    with pytest.raises(LibraryError, match=str(path)):
        Library(path)


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("format", "someone.else", "expected 'gaitopt.library.store'"),
        ("version", "99", "newer gaitopt"),
    ],
)
def test_wrong_marker_is_refused(tmp_path, key, value, message):
    path = tmp_path / "lib.db"
    Library(path, create=True).close()
    with sqlite3.connect(path) as conn:
        conn.execute("UPDATE gaitopt_library SET value = ? WHERE key = ?", (value, key))
    conn.close()
    with pytest.raises(LibraryError, match=message):
        Library(path)


def test_failed_gaits_are_stored_with_metrics(lib, compass):
    gid = lib.add(compass_gait(success=False), compass)
    entry = lib.get(gid)
    assert not entry.success and entry.summary["status"] == "Infeasible_Problem_Detected"
    assert set(entry.metrics) == set(METRICS)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_export_reads_back_with_pandas(lib, compass, tmp_path, suffix):
    pd = pytest.importorskip("pandas")
    _fill(lib, compass)
    path = lib.export(tmp_path / f"table{suffix}", success=True)
    back = pd.read_csv(path) if suffix == ".csv" else pd.read_parquet(path)
    frame = lib.to_dataframe(success=True)
    assert len(back) == len(frame) == 13
    assert set(METRICS) <= set(back.columns)
    np.testing.assert_allclose(back["step_length"], frame["step_length"])
    np.testing.assert_allclose(back["cost_of_transport"], frame["cost_of_transport"])
    assert list(back["cost_name"]) == list(frame["cost_name"])
    assert back["success"].all()
    with pytest.raises(LibraryError, match="csv or .parquet"):
        lib.export(tmp_path / "table.xlsx")


def test_backup_is_a_consistent_copy(lib, compass, tmp_path):
    _fill(lib, compass)
    with Library(lib.backup(tmp_path / "copy.db")) as copy:
        assert len(copy) == len(lib) and copy.check() == []


# --- processes -------------------------------------------------------------------------------
WRITER = textwrap.dedent(
    """
    import sys
    from library_fixtures import compass_gait
    from gaitopt.library.store import Library

    path, start, stop = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    with Library(path, create=True) as lib:
        for k in range(start, stop):
            gid = lib.add(compass_gait(step_length=0.2 + 0.001 * k))
            print(gid, k, flush=True)
    """
)


def _writer(tmp_path: Path, db: Path, start: int, stop: int) -> subprocess.Popen:
    script = tmp_path / "writer.py"
    script.write_text(WRITER)
    return subprocess.Popen(
        [sys.executable, str(script), str(db), str(start), str(stop)],
        stdout=subprocess.PIPE,
        text=True,
        env=ENV,
    )


def test_kill_9_mid_sweep_keeps_every_committed_gait(tmp_path):
    db = tmp_path / "sweep.db"
    committed: dict[int, int] = {}
    start = 0
    for delay in (0.0, 0.013, 0.029):  # kill at different moments; each run resumes the file
        child = _writer(tmp_path, db, start, start + 100_000)
        for _ in range(8):
            gid, k = map(int, child.stdout.readline().split())
            committed[gid] = k
        time.sleep(delay)
        child.send_signal(signal.SIGKILL)
        rest = child.stdout.read()  # lines already printed before the kill
        child.wait()
        assert child.returncode == -signal.SIGKILL
        for line in rest.splitlines():
            if len(parts := line.split()) == 2:
                committed[int(parts[0])] = int(parts[1])
        start = max(committed.values()) + 2  # leave room for one committed but unreported
        with Library(db) as lib:
            stored = {e.id: round((e.spec.step_length - 0.2) / 0.001) for e in lib.query()}
            assert lib.check() == []
            assert set(committed.items()) <= set(stored.items())
            assert len(stored) - len(committed) in (0, 1)  # killed between commit and print
            for e in lib.query(order_by="-id", limit=3):
                assert e.gait().q.shape == (61, 4)
        committed = stored
    with sqlite3.connect(db) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    conn.close()


def test_parallel_writers(tmp_path):
    db = tmp_path / "shared.db"
    children = [_writer(tmp_path, db, 0, 30), _writer(tmp_path, db, 15, 45)]
    outputs = [child.communicate()[0] for child in children]
    assert [child.returncode for child in children] == [0, 0]
    ids = [dict(map(int, line.split()[::-1]) for line in out.splitlines()) for out in outputs]
    for k in range(15, 30):  # both added these points: both got the one stored id
        assert ids[0][k] == ids[1][k]
    with Library(db) as lib:
        assert len(lib) == 45 and len(lib.points_done()) == 45
        assert lib.check() == []


IMPORTS = textwrap.dedent(
    """
    import json, sys, types
    if sys.argv[2] == "bypass-package-init":
        package = types.ModuleType("gaitopt")
        package.__path__ = [sys.argv[3]]
        sys.modules["gaitopt"] = package
    from gaitopt.library.store import Library
    with Library(sys.argv[1]) as lib:
        entry = lib.query(success=True)[0]
        entry.gait()
        lib.get(entry.id)
    heavy = ("casadi", "gaitopt.model.dynamics", "gaitopt.solving.solver", "gaitopt.problem.formulation")
    print(json.dumps(sorted(m for m in sys.modules if m.startswith(heavy))))
    """
)


def _imports_when_reading(tmp_path: Path, mode: str) -> list[str]:
    db = tmp_path / "read.db"
    if not db.exists():
        with Library(db, create=True) as lib:
            lib.add(compass_gait())
    out = subprocess.run(
        [sys.executable, "-c", IMPORTS, str(db), mode, str(ROOT / "gaitopt")],
        capture_output=True,
        text=True,
        env=ENV,
        check=True,
    )
    return json.loads(out.stdout)


def test_reading_a_library_needs_no_casadi(tmp_path):
    """library.py's own imports: the package's __init__ bypassed."""
    assert _imports_when_reading(tmp_path, "bypass-package-init") == []


def test_reading_a_library_through_the_package_needs_no_casadi(tmp_path):
    probe = "import sys, gaitopt; print('casadi' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=ENV)
    assert out.stdout.strip() == "False", out.stderr
    assert _imports_when_reading(tmp_path, "package") == []


def test_unopenable_path(tmp_path):
    with pytest.raises(LibraryError, match="cannot open gait library"):
        Library(tmp_path / "no" / "such" / "dir" / "lib.db", create=True)
    with pytest.raises(LibraryError, match="is a directory"):
        Library(tmp_path, create=True)


def _open_new(path: str) -> str:
    try:
        with Library(path, create=True) as lib:
            return f"ok {len(lib)}"
    except Exception as exc:  # reported, not raised: the test counts them
        return repr(exc)


def test_processes_creating_one_new_library_at_once(tmp_path):
    """Switching a brand-new file to WAL fails at once, without waiting, while another process
    holds it; opening must wait and retry instead (this raced before the fix, ~1 in 3 trials)."""
    import multiprocessing

    results = []
    with multiprocessing.get_context("spawn").Pool(4) as pool:
        for trial in range(16):
            results += pool.map(_open_new, [str(tmp_path / f"new{trial}.db")] * 4)
    assert results == ["ok 0"] * 64
