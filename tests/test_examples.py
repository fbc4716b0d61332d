"""Every example runs, so the examples stay true to the code."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.py"))
#: Examples that take tens of seconds (a sweep, a 3D robot, a study with videos): run with the
#: slow cases (``pytest -m slow``), as CI does.
SLOW = {"small_palette", "walk_bolt", "viewer_study", "styles", "forced_choice_study"}


@pytest.mark.parametrize(
    "example",
    [pytest.param(e, marks=pytest.mark.slow) if e.stem in SLOW else e for e in EXAMPLES],
    ids=lambda p: p.stem,
)
def test_example_runs(example, tmp_path):
    result = subprocess.run(
        [sys.executable, str(example)], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip()


def test_examples_write_what_they_say(tmp_path):
    subprocess.run(
        [sys.executable, str(EXAMPLES[0].parent / "solve_compass.py"), "0.45"],
        cwd=tmp_path,
        check=True,
        capture_output=True,
    )
    assert (tmp_path / "compass.gait.npz").is_file()
    assert (tmp_path / "compass_snapshots.png").stat().st_size > 1000
