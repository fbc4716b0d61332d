"""Checks across the rows of an interchange CSV, and of the rows against their study.

Why beside the reader and not in the analysis: a wrong file (two studies pasted together, a label
typed by hand, the CSV of a rating study analysed as a forced-choice one) must fail with one line
naming the row before any number is computed from it, whoever reads it (``analyze``, ``import``,
a script calling :func:`gaitopt.study.read_csv`).

The rows are :class:`gaitopt.study.responses.Rating` objects (not imported here: the reader
imports this module).
"""

from __future__ import annotations

from typing import Any

from .config import StudyError, design, study_labels


def _at(where: str, row: Any) -> str:
    place = f"row {row.line}" if row.line else f"participant {row.participant!r}"
    return f"{where} {place}" if where else place


def check_rows(rows: list, config: dict[str, Any] | None = None, where: str = "") -> None:
    """Raise :class:`StudyError` naming the first row that does not fit the others or the study.

    One design per file; each gait always with the same label; one answer per participant, gait
    (and, in all-labels, label rated); every rated or chosen label one of the study's labels (the
    gaits' own labels: those of ``config``, else those in the file). With ``config``: the study's
    design, gaits and labels.
    """
    if not rows:
        return
    first = rows[0]
    if config is not None:
        _check_study(rows, config, where)
    label_of: dict[str, tuple[str, Any]] = {}
    seen: dict[tuple[str, str, str], Any] = {}
    for row in rows:
        at = _at(where, row)
        if row.design != first.design:
            raise StudyError(
                f"{at}: design {row.design!r}, but {_at('', first)} is {first.design!r}; "
                "a responses file holds one study"
            )
        known = label_of.setdefault(row.gait, (row.label, row))
        if known[0] != row.label:
            raise StudyError(
                f"{at}: gait {row.gait!r} has label {row.label!r}, but {_at('', known[1])} "
                f"gave it {known[0]!r}"
            )
        key = (row.participant, row.gait, row.rated_label)
        if key in seen:
            also = f" as {row.rated!r}" if row.rated else ""
            raise StudyError(
                f"{at}: participant {row.participant!r} rated gait {row.gait!r}{also} again "
                f"(first in {_at('', seen[key])})"
            )
        seen[key] = row
    labels = study_labels(config) if config is not None else sorted({r.label for r in rows})
    _check_labels(rows, labels, where)


def _check_labels(rows: list, labels: list[str], where: str) -> None:
    for row in rows:
        for kind, name in (("rated", row.rated), ("chosen", row.choice)):
            if name and name not in labels:
                raise StudyError(
                    f"{_at(where, row)}: {kind} label {name!r} is not one of the study's labels "
                    f"({', '.join(labels)})"
                )


def _check_study(rows: list, config: dict[str, Any], where: str) -> None:
    kind = design(config)
    gaits = {str(g["id"]): g["label"] for g in config["gaits"]}
    for row in rows:
        at = _at(where, row)
        if row.design != kind:
            raise StudyError(
                f"{at}: design {row.design!r} does not match the study's design {kind!r}"
            )
        if row.gait not in gaits:
            raise StudyError(
                f"{at}: gait {row.gait!r} is not in the study (its gaits: {', '.join(gaits)})"
            )
        if gaits[row.gait] != row.label:
            raise StudyError(
                f"{at}: gait {row.gait!r} is {gaits[row.gait]!r} in the study, not {row.label!r}"
            )
