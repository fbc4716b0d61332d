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


def summary(gait, robot, style: str | None = None) -> dict[str, Any]:
    """``gait.summary()`` plus ``"styles"``: ``{label: score}`` and ``"style_fit"`` (the gait's
    label, margin and reason) — for a verified gait only (empty otherwise, with
    ``"styles_note"`` saying why). With ``style`` (``--style``) also ``"style"``: that label's
    score and margin and ``"style_met"``: whether it is the gait's own label."""
    out = dict(gait.summary())
    out["styles"], out["style_fit"] = {}, None
    try:
        from gaitopt.styles.ranking import StyleError, gait_fit

        fit = gait_fit(gait, robot)
    except StyleError as exc:  # not verified: no scores
        out["styles_note"] = str(exc)
        fit = None
    except Exception as exc:  # a finished solve is reported whatever its descriptors do
        out["styles_error"] = f"{type(exc).__name__}: {exc}"
        fit = None
    if fit is not None:
        out["styles"] = {k: v.score for k, v in fit.scores.items()}
        out["style_fit"] = fit.to_json()
    if style:
        out["style"] = _style_result(style, fit, gait)
    return out


def _style_result(style: str, fit, gait) -> dict[str, Any]:
    """``--style``'s verdict: the label's score and margin, whether it is met, and why not."""
    from gaitopt.styles import rules

    name = rules.label(style).name
    if fit is None:
        why = "the gait is not verified" if gait.success else "the solve did not converge"
        return {"label": name, "score": None, "margin": None, "met": False, "reason": why}
    score, margin = fit.scores[name].score, rules.margin(fit.scores, name)
    met = fit.label == name
    if met:
        why = f"{name} is its label ({fit.describe()})"
    elif fit.label:
        why = f"its label is {fit.label}, not {name} ({fit.describe()}; {name}: {fit.scores[name].reason})"
    else:
        why = f"{name} is not its own label: {fit.describe()}; {name}: {fit.scores[name].reason}"
    return {"label": name, "score": score, "margin": margin, "met": met, "reason": why}


def print_styles(s: dict[str, Any]) -> None:
    """The style lines of a solve's text summary."""
    if s.get("styles_error"):
        print(f"  styles            not scored ({s['styles_error']})")
    elif s.get("styles_note"):
        print("  styles            not scored (only verified gaits have style scores)")
    styles = s.get("styles") or {}
    if styles:
        text = ", ".join(f"{k} {v:.2f}" for k, v in sorted(styles.items(), key=lambda kv: -kv[1]))
        print(f"  styles            {text}")
        fit = s["style_fit"]
        print(f"  style label       {fit['verdict']} (margin {fit['margin']:.2f})")
    if s.get("style"):
        st = s["style"]
        if st["score"] is not None:
            print(f"  --style {st['label']:<9} score {st['score']:.2f}, margin {st['margin']:.2f}")
        print(f"  --style {'met' if st['met'] else 'MISSED'}{'':<7} {st['reason']}")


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
        for r in rows[: args.top or 5]:  # own: the gait's own label, "tie" or "none"
            print(
                f"  {r['score']:.2f} margin {r['margin']:+.2f} own {r['own']:<8} gait "
                f"{r['id']:<5} TL {r['step_length']:.2f} {r['cost']:<16} {r['reason']}"
            )
    if args.map:
        print(f"style map -> {args.map}")
    return 0


# --- gaitopt palette -----------------------------------------------------------------------------
def cmd_palette(args: argparse.Namespace) -> int:
    from gaitopt.styles.assign import assign, parse_labels
    from gaitopt.styles.palette import select
    from gaitopt.styles.ranking import open_library

    if args.labels is not None and args.k is not None:
        raise ValueError("give -k K (the most distinct gaits) or --labels L1,L2 (one per label)")
    labels = parse_labels(args.labels) if args.labels is not None else None
    out = Path(args.out) if args.out else None
    if out and out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file; give a directory for the figure and gallery")
    with open_library(args.library) as library:
        k = 6 if args.k is None else args.k
        palette = assign(library, labels) if labels else select(library, k)
        if not palette.entries:
            raise ValueError(
                "no label is any verified gait's own: "
                + "; ".join(f"{k}: {v}" for k, v in palette.missing.items())
            )
        if out:
            _draw(palette, out, args.format)
    if args.json:
        print(json.dumps(palette.to_json()))
        return 0
    print_palette(palette)
    return 0


def _draw(palette, out: Path, fmt: str) -> None:
    from viz.palette import write_figure, write_gallery

    out.mkdir(parents=True, exist_ok=True)
    write_figure(palette, out / f"palette.{fmt}")
    write_gallery(palette, out / "gallery")


def print_palette(palette) -> None:
    """The palette as text: one line per gait (label, score, margin, reason), then the missing."""
    for i, entry in enumerate(palette.entries):
        g = palette.gait_json(i)
        head = (
            f"{g['label']:<8} {g['score']:.2f} margin {g['margin']:.2f}"
            if g["label"]
            else f"{'-':<8} unnamed{'':>12}"
        )
        print(
            f"{head}  gait {entry.id:<5} TL {entry.spec.step_length:.2f} "
            f"{entry.spec.cost_name}: {g['reason']}"
        )
    for name, why in palette.missing.items():
        print(f"missing  {name}: {why}")
    if len(palette.entries) > 1:
        print(f"min pairwise distance {palette.min_pairwise_distance:.3g}")
    if palette.figure:
        print(f"figure  -> {palette.figure}\ngallery -> {palette.gallery}")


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

    p = sub.add_parser(
        "palette", help="pick the k most distinct verified gaits, or one gait per label"
    )
    p.add_argument("library", type=Path)
    p.add_argument(
        "-k", type=_positive_int, default=None, help="how many gaits (default 6; not with --labels)"
    )
    p.add_argument(
        "--labels",
        default=None,
        metavar="L1,L2,...",
        help="one distinct verified gait per label, e.g. drag,lope,saunter,shuffle,skim,stagger",
    )
    p.add_argument("--out", type=Path, default=None, help="directory for the figure and gallery")
    p.add_argument("--format", choices=["png", "svg"], default="png", help="figure format")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_palette)
