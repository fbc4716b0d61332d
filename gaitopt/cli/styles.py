"""Command-line wiring for styles: ``gaitopt styles``, ``gaitopt palette`` and the solve options
``--style LABEL`` / ``--effort QUALITIES``. Thin over :mod:`gaitopt.styles.ranking`,
:mod:`~gaitopt.styles.palette`, :mod:`~gaitopt.styles.stylemap` and
:mod:`~gaitopt.styles.synthesis`; errors are ``ValueError`` s that ``gaitopt.cli.commands`` prints in
one line (exit 2).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any


# --- gaitopt solve --style / --effort ------------------------------------------------------------
def add_solve_arguments(p: argparse.ArgumentParser) -> None:
    """The solve command's style options."""
    p.add_argument(
        "--style",
        default=None,
        metavar="LABEL",
        help="solve with a style label's cost recipe (drag, lope, saunter, shuffle, skim, stagger)",
    )
    p.add_argument(
        "--effort",
        default=None,
        metavar="QUALITIES",
        help="Laban Effort cost terms, e.g. light,sustained=2,free (light/strong, "
        "sustained/sudden, free/bound, direct/indirect)",
    )


def solve_cost(problem, args: argparse.Namespace) -> str | dict[str, float]:
    """The cost to solve with: ``args.cost``, or with ``--style``/``--effort`` the style mix (the
    style terms are then registered on the unbuilt ``problem``)."""
    style, effort = getattr(args, "style", None), getattr(args, "effort", None)
    if not style and not effort:
        return args.cost
    from gaitopt.styles.synthesis import add_terms, style_cost

    cost = style_cost(style, effort, base=args.cost)  # validates before any build
    add_terms(problem)
    return cost


def summary(gait, robot) -> dict[str, Any]:
    """``gait.summary()`` plus ``"styles": {label: score}`` (empty for a failed solve)."""
    out = dict(gait.summary())
    try:
        from gaitopt.styles.ranking import style_scores

        out["styles"] = style_scores(gait, robot) if gait.success else {}
    except Exception as exc:  # a finished solve is reported whatever its descriptors do
        out["styles"] = {}
        out["styles_error"] = f"{type(exc).__name__}: {exc}"
    return out


def print_styles(s: dict[str, Any]) -> None:
    if s.get("styles_error"):
        print(f"  styles            not scored ({s['styles_error']})")
    styles = s.get("styles") or {}
    if styles:
        text = ", ".join(f"{k} {v:.2f}" for k, v in sorted(styles.items(), key=lambda kv: -kv[1]))
        note = "" if s.get("verified") else " (unverified gait: scores describe its mesh)"
        print(f"  styles            {text}{note}")


# --- gaitopt styles ------------------------------------------------------------------------------
def cmd_styles(args: argparse.Namespace) -> int:
    from gaitopt.styles import rules
    from gaitopt.styles.ranking import open_library, rank

    labels = [rules.label(n).name for n in args.label] if args.label else None
    with open_library(args.library) as library:
        ranked = rank(library, labels)
        if args.map:
            from gaitopt.styles.stylemap import style_map_png

            style_map_png(library, args.map, color=args.map_label)
    if args.json:
        print(json.dumps({k: v[: args.top] if args.top else v for k, v in ranked.items()}))
        return 0
    for name, rows in ranked.items():
        best = rows[0]["score"] if rows else 0.0
        fit = "" if best >= rules.GOOD_FIT else "  (no gait fits this label well)"
        print(f"{name}: {rules.LABELS[name].why or rules.LABELS[name].meaning}{fit}")
        for r in rows[: args.top or 5]:
            print(
                f"  {r['score']:.2f}  gait {r['id']:<5} TL {r['step_length']:.2f} "
                f"{r['cost']:<16} {r['reason']}"
            )
    if args.map:
        print(f"style map -> {args.map}")
    return 0


# --- gaitopt palette -----------------------------------------------------------------------------
def cmd_palette(args: argparse.Namespace) -> int:
    from gaitopt.styles.palette import select
    from gaitopt.styles.ranking import open_library
    from viz.palette import write_figure, write_gallery

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file; give a directory for the figure and gallery")
    suffix = "." + args.format
    with open_library(args.library) as library:
        palette = select(library, args.k)
        out.mkdir(parents=True, exist_ok=True)
        write_figure(palette, out / f"palette{suffix}")
        write_gallery(palette, out / "gallery")
    if args.json:
        print(json.dumps(palette.to_json()))
        return 0
    for entry, s in zip(palette.entries, palette.labels, strict=True):
        print(
            f"{s.label:<8} {s.score:.2f}  gait {entry.id:<5} TL {entry.spec.step_length:.2f} "
            f"{entry.spec.cost_name}"
        )
    print(f"min pairwise distance {palette.min_pairwise_distance:.3g}")
    print(f"figure  -> {palette.figure}\ngallery -> {palette.gallery}")
    return 0


def _positive_int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def register(sub) -> None:
    """``gaitopt styles`` and ``gaitopt palette``."""
    p = sub.add_parser("styles", help="rank a library's verified gaits per style label")
    p.add_argument("library", type=Path)
    p.add_argument("--label", action="append", default=[], help="only these labels (repeat)")
    p.add_argument(
        "--top", type=_positive_int, default=None, help="gaits per label (default: 5; JSON: all)"
    )
    p.add_argument("--map", type=Path, default=None, help="write the style map (PNG)")
    p.add_argument(
        "--map-label", default=None, help="colour the map by this label's score (default: best)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_styles)

    p = sub.add_parser("palette", help="pick the k most distinct verified gaits of a library")
    p.add_argument("library", type=Path)
    p.add_argument("-k", type=_positive_int, default=6, help="how many gaits")
    p.add_argument("--out", type=Path, required=True, help="directory for the figure and gallery")
    p.add_argument("--format", choices=["png", "svg"], default="png", help="figure format")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_palette)
