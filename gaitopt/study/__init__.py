"""Viewer studies: do lay viewers see a gait's style label in it, and can they tell the gaits apart?

The protocol is the study's "Validation of Gait Styles with Lay Viewers": a consent page, a tutorial
and a quiz, training with each label's meaning and example sentence, one page per gait (with a
typed explanation) in a random order per participant, attention checks, demographics. The gait's
page follows the study's design (:mod:`gaitopt.study.config`): ``rating`` (the study's: its own
label 1..7), ``all-labels`` (every label 1..7) or ``forced-choice`` (which label fits best).

- :func:`create_study` (``gaitopt study create``) writes a study directory: pages on the vendored
  jsPsych build, each gait's meshcat animation and videos, an editable ``study.json``;
- :func:`make_server` (``gaitopt study serve``) runs it and stores every answer in SQLite;
- :func:`export_survey` / :func:`import_survey` bridge to hosted survey tools;
- :func:`analyze_ratings` (``gaitopt study analyze``) computes what the design shows (statistics
  from :mod:`gaitopt.study.stats`, figures from :mod:`gaitopt.study.charts`).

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
from .config import DESIGNS, StudyError, load_config
from .create import StudyGait, create_study, parse_gait, read_palette
from .hosted import export_survey, import_survey
from .responses import COLUMNS, Rating, ResponseStore, participant_table, read_csv, write_csv
from .stats import ChoiceStats, choice_stats, one_sample

__all__ = [
    "COLUMNS",
    "DESIGNS",
    "Analysis",
    "ChoiceStats",
    "LabelStats",
    "Rating",
    "ResponseStore",
    "StudyError",
    "StudyGait",
    "analyze_ratings",
    "bar_chart",
    "chart",
    "choice_stats",
    "create_study",
    "export_survey",
    "import_survey",
    "label_stats",
    "load_config",
    "load_responses",
    "make_server",
    "one_sample",
    "parse_gait",
    "participant_table",
    "read_csv",
    "read_palette",
    "write_csv",
]


def make_server(study_dir, host: str = "127.0.0.1", port: int = 0, allow_hosts=()):
    """A bound study server (:class:`gaitopt.study.serve.StudyServer`); ``.start()``, ``.url``."""
    from .serve import make_server as _make

    return _make(study_dir, host, port, allow_hosts)
