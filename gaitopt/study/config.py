"""The study config: every question, check and page of a viewer rating study, as editable JSON.

Why a file and not code: the protocol (the study's "Validation of Gait Styles with Lay Viewers") is
the researcher's to adapt — another quiz, other demographic questions, more attention checks, a
video instead of the 3D animation — without touching gaitopt. ``gaitopt study create`` writes
``study.json`` with the study's defaults; ``serve``, the export and the importer all read it back
through :func:`load_config`, which checks it and names the field that is wrong.

The quiz's answers go to the browser (the page loops until they are right, with as many tries as
it takes); attention checks' answers never leave the server.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

CONFIG_NAME = "study.json"
CONFIG_FORMAT = "gaitopt.study"
CONFIG_VERSION = 1
MEDIA = ("animation", "mp4", "gif")

TUTORIAL = [
    "<h2>Welcome</h2><p>In this study you will watch short animations of a walking robot and "
    "rate how well a word describes each way of walking. It takes about 15 minutes.</p>",
    "<h2>The robot</h2><p>The robot is a very simple walker seen from the side. Think of it as a "
    "person reduced to two <b>legs</b>, joined at the <b>hip</b> at the top. One leg stands on the "
    "ground while the other swings forward, then they swap, as your legs do when you walk.</p>"
    "<p>It has no knees, feet or arms: look at <i>how</i> it moves — fast or slow, long or short "
    "steps, smooth or unsteady — rather than at its shape.</p>"
    '<img src="media/robot.png" alt="the robot during one step" style="max-width: 90%; max-height: 45vh">',
    "<h2>A short quiz</h2><p>Next, two questions about the robot. Answer both correctly to go on; "
    "you may try as often as you need.</p>",
]

QUIZ = [
    {
        "prompt": "How many legs does the robot have?",
        "options": ["1", "2", "3", "4"],
        "answer": "2",
    },
    {
        "prompt": "Where are the robot's legs joined?",
        "options": ["At the knee", "At the hip", "At the foot", "They are not joined"],
        "answer": "At the hip",
    },
]

RATING = {
    "prompt": 'How accurately does the label <b>"{label}"</b> describe the movement?',
    "scale": 7,
    "low": "1 — least accurate",
    "high": "7 — most accurate",
    "explain_prompt": "Please explain your rating in a few words.",
}

CHECK_OPTIONS = ["Never", "Sometimes", "Often", "Always"]

DEMOGRAPHICS = [
    {"id": "age", "prompt": "What is your age (in years)?", "options": None},
    {
        "id": "gender",
        "prompt": "What is your gender?",
        "options": ["Female", "Male", "Non-binary", "Prefer not to say"],
    },
    {"id": "native_language", "prompt": "What is your native language?", "options": None},
    {
        "id": "english",
        "prompt": "How fluent are you in English?",
        "options": ["Native", "Fluent", "Intermediate", "Basic"],
    },
    {
        "id": "education",
        "prompt": "What is the highest level of education you have completed?",
        "options": ["Secondary school", "Bachelor's degree", "Master's degree", "Doctorate"],
    },
    {"id": "country", "prompt": "In which country do you live?", "options": None},
    {
        "id": "robots",
        "prompt": "How often do you interact with robots?",
        "options": ["Never", "Rarely", "Monthly", "Weekly or more"],
    },
    {
        "id": "movement",
        "prompt": "Have you trained in dance, acting or another movement practice?",
        "options": ["No", "Some", "Yes, for years"],
    },
    {
        "id": "animation",
        "prompt": "How often do you watch animated films or play video games?",
        "options": ["Never", "Rarely", "Monthly", "Weekly or more"],
    },
]


class StudyError(ValueError):
    """A study config, directory or request that cannot be used; the message says what and where."""


def attention_checks(n_gaits: int) -> list[dict[str, Any]]:
    """The default "human verification" questions: one after the middle gait, one after the last.

    ``after`` counts rating pages in the participant's own order (after the 2nd rating, ...).
    """
    afters = sorted({max(1, (n_gaits + 1) // 2), n_gaits})
    answers = ["Sometimes", "Always"]
    return [
        {
            "id": f"check{i + 1}",
            "after": after,
            "prompt": f"This question checks that you are reading carefully. Please select "
            f'"{answers[i % 2]}".',
            "options": list(CHECK_OPTIONS),
            "answer": answers[i % 2],
        }
        for i, after in enumerate(afters)
    ]


def default_config(gaits: list[dict[str, Any]], title: str = "How does this robot walk?") -> dict:
    """A complete config for these gaits (each ``{key, id, label, meaning, sentence, media...}``)."""
    return {
        "format": CONFIG_FORMAT,
        "version": CONFIG_VERSION,
        "title": title,
        "media": "animation",
        "randomize": True,
        "tutorial": list(TUTORIAL),
        "quiz": [dict(q) for q in QUIZ],
        "rating": dict(RATING),
        "gaits": gaits,
        "attention_checks": attention_checks(len(gaits)),
        "demographics": [dict(d) for d in DEMOGRAPHICS],
        "completion": "Thank you! Your completion code is below; enter it on the platform that "
        "sent you here.",
    }


def load_config(path: str | Path) -> dict[str, Any]:
    """Read and check ``study.json`` (or a study directory holding one)."""
    path = Path(path)
    if path.is_dir():
        path = path / CONFIG_NAME
    if not path.is_file():
        raise StudyError(f"no study config at {path}; make one with `gaitopt study create`")
    try:
        config = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise StudyError(f"{path} is not valid JSON: {exc}") from None
    check_config(config, str(path))
    return config


def _need(ok: bool, where: str, message: str) -> None:
    if not ok:
        raise StudyError(f"{where}: {message}")


def check_config(config: Any, where: str = CONFIG_NAME) -> None:
    """Raise :class:`StudyError` naming the first field that is missing or malformed."""
    _need(isinstance(config, dict), where, "the config must be a JSON object")
    _need(config.get("format") == CONFIG_FORMAT, where, f'"format" must be "{CONFIG_FORMAT}"')
    _need(config.get("media") in MEDIA, where, f'"media" must be one of {", ".join(MEDIA)}')
    gaits = config.get("gaits")
    _need(isinstance(gaits, list) and gaits, where, '"gaits" must be a non-empty list')
    keys, labels = set(), set()
    for i, gait in enumerate(gaits):
        at = f'{where}: "gaits"[{i}]'
        _need(isinstance(gait, dict), at, "must be an object")
        for field in ("key", "id", "label", "meaning", "sentence"):
            _need(field in gait, at, f'missing "{field}"')
        _need(gait["key"] not in keys, at, f"key {gait['key']!r} given twice")
        _need(gait["label"] not in labels, at, f"label {gait['label']!r} given twice")
        keys.add(gait["key"])
        labels.add(gait["label"])
    for i, q in enumerate(config.get("quiz") or []):
        _check_choice(q, f'{where}: "quiz"[{i}]')
    ids = set()
    for i, c in enumerate(config.get("attention_checks") or []):
        at = f'{where}: "attention_checks"[{i}]'
        _check_choice(c, at)
        _need(isinstance(c.get("id"), str) and c["id"] not in ids, at, '"id" missing or repeated')
        ids.add(c["id"])
        after = c.get("after")
        ok = isinstance(after, int) and 1 <= after <= len(gaits)
        _need(ok, at, f'"after" must be a rating page number 1..{len(gaits)}')
    for i, d in enumerate(config.get("demographics") or []):
        at = f'{where}: "demographics"[{i}]'
        _need(isinstance(d, dict) and isinstance(d.get("id"), str), at, 'missing "id"')
        _need(isinstance(d.get("prompt"), str), at, 'missing "prompt"')
    rating = config.get("rating")
    _need(isinstance(rating, dict), where, '"rating" must be an object')
    _need(rating.get("scale") == 7, where, '"rating"."scale" must be 7 (ratings run 1..7)')


def _check_choice(q: Any, at: str) -> None:
    _need(isinstance(q, dict), at, "must be an object")
    _need(isinstance(q.get("prompt"), str), at, 'missing "prompt"')
    options = q.get("options")
    _need(isinstance(options, list) and len(options) >= 2, at, '"options" needs two or more')
    _need(q.get("answer") in options, at, f'"answer" {q.get("answer")!r} is not one of "options"')


#: Config fields that stay on the server: where the study came from (the library's absolute
#: path tells a participant the researcher's user name and folders).
SERVER_ONLY = ("library",)


def client_config(config: dict[str, Any]) -> dict[str, Any]:
    """What the browser gets: everything but the attention checks' answers and the
    :data:`SERVER_ONLY` fields."""
    out = {k: v for k, v in json.loads(json.dumps(config)).items() if k not in SERVER_ONLY}
    for check in out.get("attention_checks") or []:
        check.pop("answer", None)
    return out
