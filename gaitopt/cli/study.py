"""``gaitopt study create|serve|export|import|analyze``: thin wiring over :mod:`gaitopt.study`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DEFAULT_PORT = 8770
#: The study designs (gaitopt.study.config.DESIGNS; repeated so registering imports nothing).
DESIGNS = ("rating", "all-labels", "forced-choice")


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``study`` sub-command (with its own sub-commands) to ``gaitopt``'s sub-parsers."""
    parser = subparsers.add_parser("study", help="viewer studies of gait style labels")
    sub = parser.add_subparsers(dest="study_command", required=True)

    create = sub.add_parser("create", help="write a study directory from library gaits and labels")
    create.add_argument("library", type=Path, help="the gait library file")
    create.add_argument(
        "--gait", action="append", default=[], metavar="ID:LABEL", help="a gait and its label"
    )
    create.add_argument(
        "--palette", type=Path, help="gaits and labels from `gaitopt palette --json`"
    )
    create.add_argument("--out", type=Path, required=True, help="the study directory to write")
    create.add_argument("--title", help="the study's title shown to participants")
    create.add_argument(
        "--design",
        choices=DESIGNS,
        default="rating",
        help="rating: each gait against its own label 1..7 (the study's); all-labels: against "
        "every label; forced-choice: which label fits best (default rating)",
    )
    create.add_argument("--no-video", action="store_true", help="skip the MP4/GIF renders")
    create.set_defaults(func=cmd_create)

    serve = sub.add_parser("serve", help="run a study: participants open it in a browser")
    serve.add_argument("dir", type=Path)
    serve.add_argument("--host", default="127.0.0.1", help="address to listen on (127.0.0.1)")
    serve.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"port ({DEFAULT_PORT})")
    serve.add_argument(
        "--allow-host",
        action="append",
        default=[],
        metavar="NAME",
        help="a public Host name to answer behind a reverse proxy (repeatable)",
    )
    serve.set_defaults(func=cmd_serve)

    export = sub.add_parser("export", help="videos and questions.csv for a hosted survey tool")
    export.add_argument("dir", type=Path)
    export.add_argument("--out", type=Path, help="where to write (DIR/export)")
    export.set_defaults(func=cmd_export)

    imp = sub.add_parser("import", help="a hosted survey's CSV export as the interchange CSV")
    imp.add_argument("csv", type=Path, help="the survey tool's CSV export")
    imp.add_argument("--study", type=Path, required=True, help="the study directory")
    imp.add_argument("--participant-column", help="the column naming participants")
    imp.add_argument("--out", type=Path, required=True, help="the interchange CSV to write")
    imp.set_defaults(func=cmd_import)

    analyze = sub.add_parser("analyze", help="the design's statistics, chart and comments")
    analyze.add_argument("responses", type=Path, help="an interchange CSV or a study directory")
    analyze.add_argument(
        "--study", type=Path, help="the study directory a CSV belongs to (its rows are checked)"
    )
    analyze.add_argument("--json", action="store_true", help="print one JSON object")
    analyze.add_argument("--figure", type=Path, help="write the design's chart (PNG or SVG)")
    analyze.add_argument(
        "--participants",
        type=Path,
        help="write one row per participant (demographics, validity, order) as CSV; "
        "needs a study directory",
    )
    analyze.set_defaults(func=cmd_analyze)
    return parser


def cmd_create(args: argparse.Namespace) -> int:
    from gaitopt.study.create import create_study, parse_gait, read_palette

    gaits = [parse_gait(g) for g in args.gait]
    if args.palette:
        gaits += read_palette(args.palette)
    print(f"gaitopt study: writing {args.out}")
    out = create_study(
        args.library, gaits, args.out, video=not args.no_video, title=args.title,
        design=args.design,
    )  # fmt: skip
    print(f"  edit {out / 'study.json'}, then run: gaitopt study serve {out}")
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    from gaitopt.loopback import is_loopback
    from gaitopt.study.serve import make_server

    try:
        server = make_server(args.dir, args.host, args.port, args.allow_host)
    except OSError as exc:
        raise ValueError(
            f"cannot listen on {args.host}:{args.port} ({exc.strerror or exc}); try another --port"
        ) from None
    for g in server.study.config["gaits"]:
        if g.get("verified") is False:
            print(f"warning: gait {g['id']} ({g['label']}) is not verified", file=sys.stderr)
    if server.study.default_consent:
        print(
            f"warning: the consent page shows gaitopt's placeholder text; put the text your "
            f'ethics board approved into {args.dir / "study.json"} ("consent")',
            file=sys.stderr,
        )
    print(f"gaitopt study: {server.url}  (Ctrl-C to stop)", flush=True)
    print(f"  answers: {server.study.store.path}", flush=True)
    if not is_loopback(args.host):
        print(
            f"warning: listening on {args.host}: anyone who can reach it can take the study",
            file=sys.stderr,
        )
    server.serve_until_interrupted()
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from gaitopt.study.hosted import export_survey

    out = export_survey(args.dir, args.out)
    print(f"wrote {out / 'questions.csv'}, {out / 'labels.csv'} and {out / 'videos'}")
    return 0


def cmd_import(args: argparse.Namespace) -> int:
    from gaitopt.study.hosted import import_survey
    from gaitopt.study.responses import write_csv

    rows, reasons = import_survey(args.csv, args.study, args.participant_column)
    write_csv(rows, args.out)
    excluded = sum(1 for why in reasons.values() if why)
    print(
        f"wrote {args.out}: {len(rows)} ratings of {len(reasons)} participants, {excluded} invalid"
    )
    return 0


def cmd_analyze(args: argparse.Namespace) -> int:
    from gaitopt.study.analyze import analyze_ratings, bar_chart, load_responses, report

    if args.figure and args.figure.suffix.lower() not in (".png", ".svg"):
        raise ValueError(f"--figure must end in .png or .svg, got {args.figure}")
    if args.participants and not args.responses.is_dir():
        raise ValueError("--participants needs a study directory (its answer store), not a CSV")
    if args.study and args.responses.is_dir():
        raise ValueError("--study is for a CSV; a study directory is checked against itself")
    rows, reasons = load_responses(args.responses, args.study)
    analysis = analyze_ratings(rows, reasons)
    if analysis.empty:
        raise ValueError(f"{args.responses} has no valid answers to analyse")
    if args.figure:
        bar_chart(analysis, args.figure)
    if args.participants:
        _write_participants(args.responses, args.participants)
    if args.json:
        print(json.dumps(analysis.to_json()))
    else:
        print(report(analysis))
        if args.figure:
            print(f"\nwrote {args.figure}")
    return 0


def _write_participants(study_dir: Path, out: Path) -> None:
    from gaitopt.study.config import load_config
    from gaitopt.study.create import RESPONSES_NAME
    from gaitopt.study.responses import ResponseStore, write_participants_csv

    with ResponseStore(study_dir / RESPONSES_NAME) as store:
        write_participants_csv(store, load_config(study_dir), out)
