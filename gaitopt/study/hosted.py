"""Hosted survey tools (Qualtrics, LimeSurvey, Google Forms, ...): the study exported, their CSV imported.

Why both directions: many groups must run on their institution's survey platform with paid crowd
workers. ``export_survey`` writes what such a tool needs to rebuild the study by hand: the videos
and ``questions.csv``, one row per question in page order, whose ``id`` column is the question name
to give it in the tool (Qualtrics: "question export tag"). ``import_survey`` reads the tool's CSV
export (one row per participant, one column per question id) back into the interchange rows, with
the validity rule of :mod:`gaitopt.study.responses`, so ``analyze`` treats both the same way.

Column names expected in an import, for each gait (``key`` as in ``study.json``, e.g. ``g3``):
``<key>_explanation`` and, by the study's design, ``<key>_rating`` (rating), ``<key>_rating_<label>``
for every label (all-labels) or ``<key>_choice`` holding a label (forced-choice); one column per
attention check ``id``; optionally ``consent`` (the consent page's agree text when agreed),
``quiz1``, ``quiz2``, ... and one column per demographic ``id``. The participant column is
``--participant-column`` or the first of ``participant``, ``PROLIFIC_PID``, ``workerId``,
``ResponseId``. Qualtrics' two extra header rows (question text and ``{"ImportId": ...}``) are
skipped.
"""

from __future__ import annotations

import csv
import os
import shutil
from pathlib import Path

from .config import DESIGNS, StudyError, design, load_config, study_labels
from .responses import Rating, page_rows, parse_rating, spreadsheet_cell, spreadsheet_row, validity

QUESTION_COLUMNS = ("id", "page", "kind", "prompt", "options", "media")
PARTICIPANT_COLUMNS = ("participant", "PROLIFIC_PID", "workerId", "ResponseId")


def questions(config: dict) -> list[dict[str, str]]:
    """The study as a flat list of questions in page order (ratings in the config's gait order:
    let the hosted tool randomise that block)."""
    rows = []
    page = 0

    def add(ident: str, kind: str, prompt: str, options=None, media: str = "") -> None:
        rows.append(
            {
                "id": ident,
                "page": str(page),
                "kind": kind,
                "prompt": prompt,
                "options": "|".join(options or []),
                "media": media,
            }
        )

    consent = config.get("consent")
    if consent:
        page += 1
        add("consent", "consent (only who agrees goes on)", consent["text"],
            [consent["agree"], consent["decline"]])  # fmt: skip
    for text in config.get("tutorial") or []:
        page += 1
        add(f"tutorial{page}", "text", text)
    page += 1
    for i, q in enumerate(config.get("quiz") or [], start=1):
        add(f"quiz{i}", "choice (must be correct to go on)", q["prompt"], q["options"])
    for g in config["gaits"]:
        page += 1
        if config.get("training", "paired") == "paired":
            add(f"{g['key']}_training", "text", _training_text(g), media=_video(g))
        else:  # the labels alone: choosing a label must not test the memory of a pairing
            add(f"{g['label']}_training", "text", _training_text(g))
    checks = {}
    for c in config.get("attention_checks") or []:
        checks.setdefault(c["after"], []).append(c)
    for n, g in enumerate(config["gaits"], start=1):
        page += 1
        for question in _page_questions(config, g):
            add(*question)
        for c in checks.get(n, []):
            page += 1
            add(c["id"], f"attention check (answer: {c['answer']})", c["prompt"], c["options"])
    page += 1
    for d in config.get("demographics") or []:
        add(d["id"], "choice" if d.get("options") else "text entry", d["prompt"], d.get("options"))
    return rows


def _page_questions(config: dict, g: dict) -> list[tuple]:
    """The questions of one gait's page, by the design: ``(id, kind, prompt, options, media)``."""
    key, kind = g["key"], design(config)
    if kind == "forced-choice":
        q = config["forced_choice"]
        labels = study_labels(config)
        return [
            (f"{key}_choice", "choice (one label; randomise the option order)", q["prompt"],
             labels, _video(g)),
            (f"{key}_explanation", "text entry (required)", q.get("explain_prompt", "")),
        ]  # fmt: skip
    rating = config["rating"]
    scale = [str(i) for i in range(1, rating["scale"] + 1)]
    kind_text = f"rating 1..7 ({rating['low']}; {rating['high']})"
    if kind == "all-labels":
        q = config["all_labels"]
        out = [
            (
                f"{key}_rating_{name}",
                kind_text,
                rating["prompt"].format(label=name),
                scale,
                _video(g) if i == 0 else "",
            )  # fmt: skip
            for i, name in enumerate(study_labels(config))
        ]
        return [*out, (f"{key}_explanation", "text entry (required)", q.get("explain_prompt", ""))]
    return [
        (f"{key}_rating", kind_text, rating["prompt"].format(label=g["label"]), scale, _video(g)),
        (f"{key}_explanation", "text entry (required)", rating["explain_prompt"]),
    ]


def answer_columns(config: dict, kind: str | None = None) -> list[str]:
    """The columns an import needs for the gaits' answers in a study of design ``kind``."""
    kind = kind or design(config)
    out = []
    for g in config["gaits"]:
        if kind == "forced-choice":
            out.append(f"{g['key']}_choice")
        elif kind == "all-labels":
            out += [f"{g['key']}_rating_{name}" for name in study_labels(config)]
        else:
            out.append(f"{g['key']}_rating")
        out.append(f"{g['key']}_explanation")
    return out


def _training_text(g: dict) -> str:
    return f'{g["label"]}: {g["meaning"]} Example: "{g["sentence"]}"'


def _video(g: dict) -> str:
    return f"videos/{g['key']}.mp4" if g.get("mp4") else ""


def export_survey(study_dir: str | os.PathLike, out: str | os.PathLike | None = None) -> Path:
    """Write ``videos/``, ``questions.csv`` and ``labels.csv`` for a hosted survey tool."""
    study_dir = Path(study_dir)
    config = load_config(study_dir)
    out = Path(out) if out else study_dir / "export"
    videos = out / "videos"
    videos.mkdir(parents=True, exist_ok=True)
    for g in config["gaits"]:
        for suffix in ("mp4", "gif"):
            if g.get(suffix):
                shutil.copy2(study_dir / "www" / g[suffix], videos / f"{g['key']}.{suffix}")
    with (out / "questions.csv").open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, QUESTION_COLUMNS, lineterminator="\n")
        writer.writeheader()
        for row in questions(config):
            writer.writerow({k: spreadsheet_cell(v) for k, v in row.items()})
    with (out / "labels.csv").open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(["label", "meaning", "example"])
        for g in config["gaits"]:
            writer.writerow(spreadsheet_row([g["label"], g["meaning"], g["sentence"]]))
    return out


def _header_rows(records: list[dict]) -> int:
    """How many rows under the header are Qualtrics' question text and ``{"ImportId": ...}`` rows
    (recognised by the ImportId row; other tools have none)."""

    def import_ids(rec: dict) -> bool:
        return any(str(v or "").lstrip().startswith('{"ImportId"') for v in rec.values())

    for n in (2, 1):
        if len(records) >= n and import_ids(records[n - 1]):
            return n
    return 0


def import_survey(
    path: str | os.PathLike, study_dir: str | os.PathLike, participant_column: str | None = None
) -> tuple[list[Rating], dict[str, list[str]]]:
    """A hosted survey's CSV export as interchange rows, and each participant's exclusion reasons."""
    path = Path(path)
    config = load_config(study_dir)
    if not path.is_file():
        raise FileNotFoundError(f"no survey export at {path}")
    try:
        return _import(path, config, participant_column)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise StudyError(f"{path} is not a readable CSV file (UTF-8): {exc}") from None


def _import(path: Path, config: dict, participant_column: str | None):
    with path.open(newline="", encoding="utf-8-sig") as f:
        reader = csv.DictReader(f)
        fields = reader.fieldnames or []
        pcol = participant_column or next((c for c in PARTICIPANT_COLUMNS if c in fields), None)
        if pcol is None or pcol not in fields:
            raise StudyError(
                f"{path}: no participant column (looked for "
                f"{participant_column or ', '.join(PARTICIPANT_COLUMNS)}); "
                "name it with --participant-column"
            )
        _check_columns(path, config, fields)
        records = list(reader)
        skip = _header_rows(records)
        rows, reasons, seen = [], {}, {}
        for n, rec in enumerate(records[skip:], start=2 + skip):
            where = f"{path} row {n}"
            pid = (rec.get(pcol) or "").strip()
            if not pid:
                raise StudyError(f"{where}: empty {pcol}")
            if pid in seen:
                raise StudyError(f"{where}: participant {pid!r} again (first in row {seen[pid]})")
            seen[pid] = n
            participant, pages = _participant(rec, pid, config, where)
            why = validity(participant, config)
            reasons[pid] = why
            for g, value in pages:
                rows += page_rows(pid, g, value, not why, config)
    return rows, reasons


def _check_columns(path: Path, config: dict, fields: list[str]) -> None:
    """This study's answer and check columns are all there; one line if the export is another
    design's (its columns there, this design's not)."""
    kind = design(config)
    missing = [c for c in answer_columns(config) if c not in fields]
    other = next(
        (d for d in DESIGNS if d != kind and all(c in fields for c in answer_columns(config, d))),
        None,
    )
    if missing and other:
        raise StudyError(
            f"{path}: its columns are those of a {other} study, but this study's design is "
            f"{kind} (it needs {', '.join(missing[:3])}, ...); import it into its own study"
        )
    missing += [c["id"] for c in config.get("attention_checks") or [] if c["id"] not in fields]
    if missing:
        raise StudyError(f"{path}: missing column(s) {', '.join(missing)} (see questions.csv)")


def _participant(rec: dict, pid: str, config: dict, where: str):
    """The answers of one export row in the store's shape (for :func:`validity`), and the gaits'
    page answers ``[(gait, value)]``."""
    answers: dict[str, dict] = {"quiz": {}, "rating": {}, "check": {}, "demographic": {}}
    consent = config.get("consent")
    if consent:
        # without a consent column, the hosted tool let nobody on who did not agree
        agreed = (rec.get("consent") or consent["agree"]).strip() == consent["agree"]
        answers["consent"] = {"consent": {"value": agreed, "correct": None}}
    quiz = config.get("quiz") or []
    quiz_cols = [f"quiz{i}" for i in range(1, len(quiz) + 1)]
    if all(c in rec for c in quiz_cols):
        ok = all(
            (rec[c] or "").strip() == q["answer"] for c, q in zip(quiz_cols, quiz, strict=True)
        )
    else:
        ok = True  # the hosted tool let nobody past its quiz without the right answers
    answers["quiz"]["1"] = {"value": None, "correct": ok}
    for c in config.get("attention_checks") or []:
        value = (rec.get(c["id"]) or "").strip()
        if value:
            answers["check"][c["id"]] = {"value": value, "correct": value == c["answer"]}
    for d in config.get("demographics") or []:
        if (rec.get(d["id"]) or "").strip():
            answers["demographic"][d["id"]] = {"value": rec[d["id"]].strip(), "correct": None}
    pages = []
    for g in config["gaits"]:
        value = _page_value(rec, g, config, where)
        if value is not None:
            answers["rating"][g["key"]] = {"value": value, "correct": None}
            pages.append((g, value))
    return {"id": pid, "answers": answers}, pages


def _page_value(rec: dict, g: dict, config: dict, where: str) -> dict | None:
    """One gait's answer from its columns, shaped as the server stores it; None if unanswered."""
    key, kind = g["key"], design(config)
    explanation = rec.get(f"{key}_explanation") or ""
    if kind == "forced-choice":
        cell = (rec.get(f"{key}_choice") or "").strip()
        if not cell:
            return None
        labels = study_labels(config)
        if cell.lower() not in labels:
            raise StudyError(
                f"{where} field {key}_choice: {cell!r} is not one of the study's labels "
                f"({', '.join(labels)})"
            )
        return {"choice": cell.lower(), "explanation": explanation}
    if kind == "all-labels":
        cols = {name: f"{key}_rating_{name}" for name in study_labels(config)}
        cells = {name: (rec.get(col) or "").strip() for name, col in cols.items()}
        if not any(cells.values()):
            return None
        empty = [cols[n] for n, v in cells.items() if not v]
        if empty:
            raise StudyError(f"{where} field {empty[0]}: empty; rate every label of a gait or none")
        ratings = {n: parse_rating(v, f"{where} field {cols[n]}") for n, v in cells.items()}
        return {"ratings": ratings, "explanation": explanation}
    cell = (rec.get(f"{key}_rating") or "").strip()
    if not cell:
        return None
    return {"rating": parse_rating(cell, f"{where} field {key}_rating"), "explanation": explanation}
