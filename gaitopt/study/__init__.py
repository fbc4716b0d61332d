"""Viewer rating studies: do lay viewers agree that a gait looks like its style label?

The protocol is the study's "Validation of Gait Styles with Lay Viewers": a tutorial and a quiz,
training with each gait's label, meaning and example sentence, one rating page per gait (1..7 and a
typed explanation) in a random order per participant, attention checks, demographics, and per-label
statistics against the middle rating 4.

- :func:`create_study` (``gaitopt study create``) writes a study directory: pages on the vendored
  jsPsych build, each gait's meshcat animation and videos, an editable ``study.json``;
- :func:`make_server` (``gaitopt study serve``) runs it and stores every answer in SQLite;
- :func:`export_survey` / :func:`import_survey` bridge to hosted survey tools;
- :func:`analyze_ratings` (``gaitopt study analyze``) computes what the study reports.

Importing this package is light: the CLI imports it to register the sub-command.
"""

from __future__ import annotations

from .analyze import (
    Analysis,
    LabelStats,
    analyze_ratings,
    bar_chart,
    chart,
    label_stats,
    load_responses,
)
from .config import StudyError, load_config
from .create import StudyGait, create_study, parse_gait, read_palette
from .hosted import export_survey, import_survey
from .responses import COLUMNS, Rating, ResponseStore, read_csv, write_csv

__all__ = [
    "COLUMNS",
    "Analysis",
    "LabelStats",
    "Rating",
    "ResponseStore",
    "StudyError",
    "StudyGait",
    "analyze_ratings",
    "bar_chart",
    "chart",
    "create_study",
    "export_survey",
    "import_survey",
    "label_stats",
    "load_config",
    "load_responses",
    "make_server",
    "parse_gait",
    "read_csv",
    "read_palette",
    "write_csv",
]


def make_server(study_dir, host: str = "127.0.0.1", port: int = 0, allow_hosts=()):
    """A bound study server (:class:`gaitopt.study.serve.StudyServer`); ``.start()``, ``.url``."""
    from .serve import make_server as _make

    return _make(study_dir, host, port, allow_hosts)
