"""A small gait library and a study made from it, for the viewer-study tests (no solver involved).

Three hand-made compass gaits (see ``library_fixtures``) with distinct step lengths and times, so
they are three distinct library points; the study rates them as drag, lope and skim.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from library_fixtures import compass_gait  # noqa: E402

from gaitopt.library.store import Library  # noqa: E402
from gaitopt.model.robot import load_robot  # noqa: E402
from gaitopt.study import StudyGait, create_study  # noqa: E402

GAITS = ((0.3, 0.5, "drag"), (0.5, 0.8, "lope"), (0.6, 1.2, "skim"))


def make_library(path: Path) -> list[int]:
    """Write the three gaits to a new library at ``path``; their ids."""
    robot = load_robot("compass")
    with Library(path, create=True) as library:
        return [
            library.add(compass_gait(step_length=length, step_time=time), robot)
            for length, time, _ in GAITS
        ]


def make_study(
    root: Path, *, video: bool = False, design: str = "rating"
) -> tuple[Path, Path, list[int]]:
    """(study dir, library path, gait ids) of a fresh study of ``design`` under ``root``."""
    library = root / "gaits.sqlite"
    ids = make_library(library)
    gaits = [StudyGait(i, label) for i, (_, _, label) in zip(ids, GAITS, strict=True)]
    out = create_study(
        library, gaits, root / "study", video=video, design=design, log=lambda *_: None
    )
    return out, library, ids


def redesign(study_dir: Path, design: str, out: Path) -> Path:
    """A copy of a study (no answers) as ``create_study(..., design=design)`` would have written
    it: the same pages and media, the design's default config for the same gaits. Cheaper than
    rendering the gaits again."""
    from gaitopt.study.config import default_config

    shutil.copytree(study_dir, out, ignore=shutil.ignore_patterns("responses.*", "*.csv"))
    old = json.loads((study_dir / "study.json").read_text())
    config = default_config(old["gaits"], design=design)
    config["library"] = old["library"]
    (out / "study.json").write_text(json.dumps(config, indent=2))
    return out
