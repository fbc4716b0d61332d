"""``gaitopt study create``: a complete viewer study directory from gaits of a library and labels.

A study directory holds everything a study needs, and nothing is fetched at run time::

    DIR/study.json          the editable config (questions, quiz, checks, demographics, gaits)
    DIR/www/                what ``gaitopt study serve`` serves, and nothing else
        index.html, labels.html, static/ (the pages and the vendored jsPsych build)
        media/<key>.html    each gait's offline meshcat animation (robot.png: the tutorial's)
        media/<key>.mp4/.gif  the same walk as a short video (hosted platforms take videos)
    DIR/export/             for hosted survey tools: videos/, questions.csv (see hosted.py)
    DIR/responses.sqlite    written by ``serve``: every answer as it is given

Why labels come only from :mod:`gaitopt.styles.catalogue`: the meaning and example sentence shown in
training are the study's own table, one source shared with style scoring and palettes.
"""

from __future__ import annotations

import json
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from gaitopt.styles.catalogue import label as catalogue_label

from .config import CONFIG_NAME, DESIGNS, StudyError, default_config

STATIC = Path(__file__).resolve().parent / "static"
RESPONSES_NAME = "responses.sqlite"


@dataclass(frozen=True)
class StudyGait:
    """One gait of a study: its library id and the label viewers rate it against."""

    id: int
    label: str


def parse_gait(text: str) -> StudyGait:
    """``"ID:LABEL"`` (from ``--gait``) as a :class:`StudyGait`; the label must be in the catalogue."""
    ident, sep, name = str(text).partition(":")
    if not sep or not name.strip():
        raise StudyError(f"--gait expects ID:LABEL (e.g. 3:drag), got {text!r}")
    try:
        gait_id = int(ident)
    except ValueError:
        raise StudyError(f"--gait {text!r}: the id {ident!r} is not an integer") from None
    return StudyGait(gait_id, catalogue_label(name).name)


def read_palette(path: str | Path, warn=None) -> list[StudyGait]:
    """The gaits and labels of a ``gaitopt palette --json`` file (its ``gaits``: id and label).

    Whatever ``gaitopt palette --json`` prints is read: a gait it left unnamed (``"label":
    null``: a tie, a poor fit, or a label another gait has) has no label to rate, so it is left
    out with a warning; ``"missing"`` labels are reported the same way."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no palette file at {path}")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise StudyError(f"{path} is not valid JSON: {exc}") from None
    gaits = data.get("gaits") if isinstance(data, dict) else None
    if not isinstance(gaits, list):
        raise StudyError(f'{path}: expected {{"gaits": [{{"id", "label", ...}}, ...]}}')
    warn = warn or (lambda message: print(f"warning: {message}", file=sys.stderr))
    out = []
    for i, item in enumerate(gaits):
        if not isinstance(item, dict) or "id" not in item or "label" not in item:
            raise StudyError(f'{path}: "gaits"[{i}] needs an "id" and a "label"')
        if item["label"] is None:
            warn(f"{path}: gait {item['id']} has no label of its own; it is left out")
            continue
        out.append(parse_gait(f"{item['id']}:{item['label']}"))
    for item in data.get("missing") or []:
        if isinstance(item, dict) and item.get("label"):
            warn(f"{path}: no gait for label {item['label']!r} ({item.get('reason', '')})")
    if not out:
        raise StudyError(
            f"{path}: no gait with a label (a study rates each gait against its label)"
        )
    return out


def check_gaits(gaits: list[StudyGait]) -> None:
    """Each gait once and each label once: a label rated twice would confound its mean."""
    if not gaits:
        raise StudyError("a study needs at least one gait: give --gait ID:LABEL or --palette")
    seen_label: dict[str, int] = {}
    seen_id: set[int] = set()
    for g in gaits:
        if g.label in seen_label:
            raise StudyError(
                f"label {g.label!r} given twice (gaits {seen_label[g.label]} and {g.id}); "
                "each gait needs its own label"
            )
        if g.id in seen_id:
            raise StudyError(f"gait {g.id} given twice; each gait is rated once")
        seen_label[g.label] = g.id
        seen_id.add(g.id)


def create_study(
    library: str | Path,
    gaits: list[StudyGait],
    out: str | Path,
    *,
    video: bool = True,
    title: str | None = None,
    design: str = "rating",
    log=print,
) -> Path:
    """Write a study directory (see the module docstring) and return its path.

    ``design``: ``rating`` (the study's: each gait against its own label), ``all-labels`` (each
    gait against every label) or ``forced-choice`` (which label fits each gait best); see
    :mod:`gaitopt.study.config`. Fails before writing anything on an unknown design, gait id or
    label, and refuses a directory that already holds responses (they are finished work).
    """
    from gaitopt.library.store import Library

    if design not in DESIGNS:
        raise StudyError(f"unknown --design {design!r}; choose one of {', '.join(DESIGNS)}")
    check_gaits(gaits)
    if design != "rating" and len(gaits) < 2:
        raise StudyError(f"a {design} study compares labels: give two or more gaits")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise StudyError(f"--out {out} is a file; give a directory for the study")
    if (out / RESPONSES_NAME).exists():
        raise StudyError(
            f"{out} already holds responses ({RESPONSES_NAME}); choose a new --out directory"
        )
    library = Path(library)
    if not library.is_file():
        raise FileNotFoundError(f"no gait library file at {library}")
    with Library(library, readonly=True) as lib:
        entries = []
        for g in gaits:
            try:
                entries.append(lib.get(g.id))
            except KeyError:
                ids = [e.id for e in lib.query()]
                raise StudyError(
                    f"gait id {g.id} is not in library {library} (its ids: "
                    f"{_ranges(ids) or 'none'})"
                ) from None
        for g, entry in zip(gaits, entries, strict=True):
            if entry.summary.get("verified") is False:
                print(
                    f"warning: gait {g.id} ({g.label}) is not verified by forward simulation",
                    file=sys.stderr,
                )
        www = out / "www"
        _copy_pages(www)
        records = [
            _render(g, entry, www / "media", video, log)
            for g, entry in zip(gaits, entries, strict=True)
        ]
        _robot_figure(entries[0], www / "media" / "robot.png")
    config = default_config(records, design=design, **({"title": title} if title else {}))
    config["library"] = str(library.resolve())
    (out / CONFIG_NAME).write_text(json.dumps(config, indent=2) + "\n", encoding="utf-8")
    if video:
        from .hosted import export_survey

        export_survey(out)
    return out


def _ranges(ids: list[int]) -> str:
    ids = sorted(ids)
    if len(ids) > 12:
        return f"{ids[0]}..{ids[-1]}"
    return ", ".join(map(str, ids))


def _copy_pages(www: Path) -> None:
    """The pages and vendored scripts: copied so the directory serves on its own."""
    www.mkdir(parents=True, exist_ok=True)
    for name in ("index.html", "labels.html"):
        shutil.copy2(STATIC / name, www / name)
    dest = www / "static"
    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(STATIC, dest, ignore=shutil.ignore_patterns("*.html", "__pycache__", "*.py"))


def _robot_figure(entry, path: Path) -> None:
    """The tutorial's picture of the robot: one step of the first gait as a stick figure."""
    import viz
    from gaitopt.results.gait_robot import gait_robot

    gait = entry.gait()
    viz.snapshot_figure(gait, gait_robot(gait), n=6, path=path, dpi=80)


def _render(g: StudyGait, entry, media: Path, video: bool, log) -> dict:
    """One gait's animation (and videos), and its config record."""
    import viz
    from gaitopt.results.gait_robot import gait_robot

    lab = catalogue_label(g.label)
    key = f"g{g.id}"
    gait = entry.gait()
    robot = gait_robot(gait, where=f"gait {g.id}")
    media.mkdir(parents=True, exist_ok=True)
    viz.export_html(gait, robot, media / f"{key}.html")
    record = {
        "key": key,
        "id": g.id,
        "label": lab.name,
        "meaning": lab.meaning,
        "sentence": lab.sentence,
        "animation": f"media/{key}.html",
        "verified": entry.summary.get("verified"),
        "step_length": float(entry.spec.step_length),
        "step_time": float(gait.step_time),
    }
    if video:
        from viz.video import export_video

        for suffix in ("mp4", "gif"):
            export_video(gait, robot, media / f"{key}.{suffix}")
            record[suffix] = f"media/{key}.{suffix}"
    log(f"  gait {g.id}: {lab.name} ({'animation, mp4, gif' if video else 'animation'})")
    return record
