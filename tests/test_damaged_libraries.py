"""Damaged and read-only gait libraries (issue 25): ``library check`` says the few true problems of
any file with bounded work, ``repair`` keeps exactly the gaits that are whole, a library that
cannot be written is read, and a damaged row is skipped and named by every reader.

The independent facts are the gaits written before the damage: a salvaged gait must equal its
original array for array, and the rows a check names are exactly the rows the test broke.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from cli_runner import run
from library_fixtures import compass_gait

from gaitopt.library.health import check_file, salvage
from gaitopt.library.store import DamagedGaitWarning, Library, LibraryError
from gaitopt.model.robot import load_robot

#: Seconds a check of a small damaged file may take: a guard against a hang, not a target.
HANG = 60.0
PAGE = 4096


@pytest.fixture(scope="module")
def originals(tmp_path_factory) -> tuple[Path, dict[int, np.ndarray]]:
    """A sound 20-gait library and each gait's q by id (written before any damage)."""
    path = tmp_path_factory.mktemp("sound") / "sound.sqlite"
    robot = load_robot("compass")
    with Library(path, create=True) as library:
        ids = [library.add(compass_gait(step_length=0.3 + 0.02 * k), robot) for k in range(20)]
        qs = {i: library.load_gait(i).q for i in ids}
    return path, qs


def copy_of(originals, tmp_path: Path, name: str = "lib.sqlite") -> Path:
    path = tmp_path / name
    shutil.copyfile(originals[0], path)
    return path


def salvaged_q(path: Path) -> dict[str, np.ndarray]:
    with Library(path) as library:
        return {e.point: e.gait().q for e in library.query()}


def original_q_by_point(originals) -> dict[str, np.ndarray]:
    with Library(originals[0]) as library:
        return {e.point: originals[1][e.id] for e in library.query()}


def timed_check(path: Path) -> list[str]:
    start = time.monotonic()
    problems = check_file(path)
    assert time.monotonic() - start < HANG
    return problems


# --- files that are not (whole) libraries ---------------------------------------------------------
def test_a_truncated_library_is_one_line_and_its_whole_gaits_are_salvaged(originals, tmp_path):
    path = copy_of(originals, tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * 0.6)])
    problems = timed_check(path)
    assert 1 <= len(problems) <= 3, problems
    assert "is truncated: its header says" in problems[0]
    code, out, err = run(["library", "check", str(path)])
    assert code == 1 and err == ""
    result = salvage(path, tmp_path / "saved.sqlite")
    assert result.copied and result.copied == sorted(result.copied)
    # the whole gaits are the first ones (the file is written in id order), each exactly itself
    assert result.copied == list(range(1, len(result.copied) + 1))
    want = original_q_by_point(originals)
    for point, q in salvaged_q(tmp_path / "saved.sqlite").items():
        np.testing.assert_array_equal(q, want[point])


@pytest.mark.parametrize("kind", ["random bytes after the header", "foreign schema", "empty"])
def test_a_file_that_is_no_library_is_one_problem_and_nothing_is_salvaged(
    originals, tmp_path, kind
):
    path = tmp_path / "lib.sqlite"
    if kind == "random bytes after the header":
        data = originals[0].read_bytes()
        noise = np.random.default_rng(3).bytes(len(data) - 100)
        path.write_bytes(data[:100] + noise)
    elif kind == "foreign schema":
        with contextlib.closing(sqlite3.connect(path)) as conn:
            conn.execute("CREATE TABLE notes (x)")
            conn.commit()
    else:
        path.write_bytes(b"")
    problems = timed_check(path)
    assert len(problems) == 1, problems
    code, out, err = run(["library", "repair", str(path), "--out", str(tmp_path / "new.sqlite")])
    assert code == 1 and "nothing salvaged" in out, (code, out, err)
    assert not (tmp_path / "new.sqlite").exists()


def test_a_huge_sequence_over_an_unreadable_table_is_bounded_work(originals, tmp_path):
    """The gaits table's root page overwritten and sqlite_sequence at 1e12: on main every id up
    to the sequence was probed (a hang); now a few seeks find that nothing can be read."""
    path = copy_of(originals, tmp_path)
    with contextlib.closing(sqlite3.connect(path)) as conn:
        conn.execute("UPDATE sqlite_sequence SET seq = 1000000000000 WHERE name = 'gaits'")
        conn.commit()
        root = conn.execute("SELECT rootpage FROM sqlite_master WHERE name = 'gaits'").fetchone()
    data = bytearray(path.read_bytes())
    data[(root[0] - 1) * PAGE : root[0] * PAGE] = b"\xff" * PAGE
    path.write_bytes(bytes(data))
    problems = timed_check(path)
    assert 1 <= len(problems) <= 5, problems
    assert any("gaits table" in p for p in problems)
    result = salvage(path, tmp_path / "saved.sqlite")
    assert result.copied == [] and not (tmp_path / "saved.sqlite").exists()


def test_damaged_pages_mid_file_lose_only_the_gaits_in_them(originals, tmp_path):
    path = copy_of(originals, tmp_path)
    data = bytearray(path.read_bytes())
    middle = len(data) // PAGE // 2
    data[middle * PAGE : (middle + 2) * PAGE] = np.random.default_rng(1).bytes(2 * PAGE)
    path.write_bytes(bytes(data))
    problems = timed_check(path)
    assert problems and len(problems) <= 10, problems
    result = salvage(path, tmp_path / "saved.sqlite")
    assert 0 < len(result.copied) < 20
    want = original_q_by_point(originals)
    saved = salvaged_q(tmp_path / "saved.sqlite")
    assert len(saved) == len(result.copied)
    for point, q in saved.items():  # every salvaged gait is whole and is itself
        np.testing.assert_array_equal(q, want[point])
    code, out, err = run(["library", "repair", str(path), "--out", str(tmp_path / "again.sqlite")])
    assert code == 0 and f"copied {len(result.copied)} readable gaits (ids " in out, err


# --- one damaged row ------------------------------------------------------------------------------
def corrupt_rows(path: Path, ids: dict[int, str]) -> None:
    with contextlib.closing(sqlite3.connect(path)) as conn:
        for gait_id, spec in ids.items():
            conn.execute("UPDATE gaits SET spec = ? WHERE id = ?", (spec, gait_id))
        conn.commit()


def test_check_names_exactly_the_corrupted_rows(originals, tmp_path):
    path = copy_of(originals, tmp_path)
    broken = {3: "{not json", 4: "[]", 11: '{"robot": 5}'}
    corrupt_rows(path, broken)
    problems = timed_check(path)
    named = {int(p.split(":")[0].split()[-1]) for p in problems if p.startswith("gait ")}
    named |= {i for p in problems if p.startswith("gaits ") for i in _range(p)}
    assert named == set(broken), problems
    result = salvage(path, tmp_path / "saved.sqlite")
    assert sorted(result.copied) == sorted(set(range(1, 21)) - set(broken))


def _range(problem: str) -> range:
    first, last = problem.split(":")[0].split()[-1].split("-")
    return range(int(first), int(last) + 1)


def test_a_damaged_row_is_skipped_and_named_by_queries_and_the_studio(originals, tmp_path):
    path = copy_of(originals, tmp_path)
    corrupt_rows(path, {3: "{not json"})
    with Library(path) as library, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        entries = library.query()
    assert sorted(e.id for e in entries) == [i for i in range(1, 21) if i != 3]
    assert library.damaged.keys() == {3}
    (warning,) = [w for w in caught if issubclass(w.category, DamagedGaitWarning)]
    assert str(path) in str(warning.message) and "gait 3" in str(warning.message)

    from viz.studio.app import Studio

    studio = Studio(library_dirs=[tmp_path])
    try:
        opened = studio.library_open({"path": str(path)})
        found = studio.library_query({"path": str(path)})
    finally:
        studio.close()
    assert opened["count"] == 19 and [d["id"] for d in opened["damaged"]] == [3]
    assert found["matched"] == 19 and [d["id"] for d in found["damaged"]] == [3]


def test_a_sweep_into_a_library_with_a_damaged_row_goes_on_and_names_it(originals, tmp_path):
    """On main the sweep ended with 'error: Expecting property name enclosed in double quotes'
    (no file, no row) after its solve."""
    path = copy_of(originals, tmp_path)
    corrupt_rows(path, {3: "{not json"})
    argv = ["sweep", "--executor", "serial", "--no-refine", "--step-length", "0.45"]
    code, out, err = run([*argv, "--cost", "effort", "--library", str(path)])
    assert code == 0, err
    assert f"warning: {path}: skipped gait 3: its spec is not a readable gait spec" in err
    assert "Traceback" not in err
    with Library(path) as library:  # the new gait is stored beside the 20 old rows
        assert len(library) == 21
        assert library.query(id=21)[0].spec.step_length == pytest.approx(0.45)


def test_a_gait_id_no_library_can_hold_is_a_one_line_error(originals, tmp_path):
    """--gait 100000000000000000000000:drag was an OverflowError traceback."""
    out = tmp_path / "study"
    code, stdout, err = run(
        ["study", "create", str(originals[0]), "--gait", f"{10**23}:drag", "--out", str(out)]
    )
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "is not in library" in err and "Traceback" not in err
    with Library(originals[0]) as library:
        with pytest.raises(KeyError):
            library.get(10**23)
        assert library.query(id=10**23) == []


# --- read-only ------------------------------------------------------------------------------------
def _read_only_mount() -> list[str] | None:
    """A command prefix that runs its command with DIR read-only (``ro DIR cmd...``), or None."""
    if os.geteuid() != 0:
        return ["sh", "-c", 'chmod -R a-w "$0" && exec "$@"']
    if shutil.which("unshare") is None:
        return None
    probe = subprocess.run(["unshare", "-m", "true"], capture_output=True)
    if probe.returncode != 0:
        return None
    script = 'mount --bind "$0" "$0" && mount -o remount,bind,ro "$0" "$0" && exec "$@"'
    return ["unshare", "-m", "sh", "-c", script]


def test_a_sound_library_on_a_read_only_mount_is_read_and_writes_say_read_only(originals, tmp_path):
    prefix = _read_only_mount()
    if prefix is None:
        pytest.skip("cannot make a read-only directory here")
    folder = tmp_path / "ro"
    folder.mkdir()
    path = copy_of(originals, folder)
    probe = textwrap.dedent(
        f"""
        import json, sys
        from gaitopt.library.store import Library, LibraryError
        with Library({str(path)!r}) as library:
            out = {{"readonly": library.readonly, "ids": [e.id for e in library.query()]}}
            try:
                library.check_writable()
            except LibraryError as exc:
                out["write"] = str(exc)
        print(json.dumps(out))
        """
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    done = subprocess.run(
        [*prefix, str(folder), sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        env=env,
        timeout=HANG,
    )
    assert done.returncode == 0, done.stderr
    answer = json.loads(done.stdout.strip().splitlines()[-1])
    assert answer["readonly"] is True
    assert answer["ids"] == sorted(originals[1])
    assert "is read-only" in answer["write"] and "not readable" not in answer["write"]
    sweep = [sys.executable, "-m", "gaitopt.cli", "sweep", "--library", str(path)]
    done = subprocess.run(
        [*prefix, str(folder), *sweep, "--step-length", "0.5", "--cost", "effort"],
        capture_output=True,
        text=True,
        env=env,
        timeout=HANG,
    )
    assert done.returncode == 2 and "read-only" in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_read_only_opening_never_writes_and_refuses_writes(originals, tmp_path):
    path = copy_of(originals, tmp_path)
    before = path.read_bytes()
    with Library(path, readonly=True) as library:
        assert len(library.query()) == 20
        with pytest.raises(LibraryError, match="read-only"):
            library.add(compass_gait(step_length=0.77))
    assert path.read_bytes() == before


def test_an_old_library_opened_read_only_gets_its_missing_columns_from_the_spec(
    originals, tmp_path
):
    """A library from before step_width existed, read without writing it: the column is what
    each row's spec says (a read-write open backfills the same values into the file)."""
    path = copy_of(originals, tmp_path)
    with contextlib.closing(sqlite3.connect(path)) as conn:
        conn.execute("ALTER TABLE gaits DROP COLUMN step_width")
        conn.execute("UPDATE gaits SET spec = json_set(spec, '$.step_width', 0.25) WHERE id = 2")
        conn.commit()
    with Library(path, readonly=True) as library:
        widths = library.to_dataframe().set_index("id")["step_width"]
    assert widths[2] == 0.25 and widths.drop(2).eq(0.0).all()
