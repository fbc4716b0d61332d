"""The study config: every question, check and page of a viewer study, as editable JSON.

Why a file and not code: the protocol (the study's "Validation of Gait Styles with Lay Viewers") is
the researcher's to adapt — another quiz, other demographic questions, more attention checks, a
video instead of the 3D animation — without touching gaitopt. ``gaitopt study create`` writes
``study.json`` with the study's defaults; ``serve``, the export and the importer all read it back
through :func:`load_config`, which checks it and names the field that is wrong.

The quiz's answers go to the browser (the page loops until they are right, with as many tries as
it takes); attention checks' answers never leave the server.

Designs (``"design"``; a config without one is the study's ``rating``):

- ``rating``: each gait against its own label, 1..7 (the study's question);
- ``all-labels``: each gait against every label of the study, 1..7: whether a gait's own label
  fits it *better than the others*, which a rating of its own label alone cannot show;
- ``forced-choice``: which of the study's labels fits each gait best: whether viewers can tell
  the gaits apart by their labels, scored against chance.

Why the two new designs train with the labels only (``"training": "labels"``) and not with each
gait beside its label as the study did: after a paired training, choosing a gait's label tests the
viewer's memory of that pairing, not whether the label is seen in the movement.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

CONFIG_NAME = "study.json"
CONFIG_FORMAT = "gaitopt.study"
CONFIG_VERSION = 2  # 2: designs, consent, Mechanical Turk (version 1 configs still open)
MEDIA = ("animation", "mp4", "gif")
DESIGNS = ("rating", "all-labels", "forced-choice")
TRAINING = ("paired", "labels")
#: Where Mechanical Turk's ExternalQuestion tells a page to submit (its ``turkSubmitTo``): the
#: page POSTs the assignment only to one of these origins, so a link cannot send it elsewhere.
MTURK_HOSTS = ["https://www.mturk.com", "https://workersandbox.mturk.com"]

CONSENT = {
    "text": "<h2>Consent to take part</h2><p>You are invited to a study of how people see robot "
    "movement. You will watch short animations of a walking robot and answer questions about "
    "them; it takes about 15 minutes. There are no known risks. Your answers are stored under a "
    "random identifier with the demographic answers you choose to give, and are used only for "
    "research. Taking part is voluntary: you may stop at any time.</p>"
    "<p><i>Researchers: replace this text in study.json with the one your ethics board approved, "
    "naming who runs the study and how to contact them.</i></p>",
    "agree": "I agree to take part",
    "decline": "I do not agree",
    "declined": "Thank you. You have not taken part in the study; you may close this page.",
}

#: What a viewer does on each gait's page, as the welcome page says it.
TASKS = {
    "rating": "rate how well a word describes each way of walking",
    "all-labels": "rate how well each of a few words describes each way of walking",
    "forced-choice": "choose which of a few words describes each way of walking best",
}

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

ALL_LABELS = {
    "prompt": "How accurately does each label describe the movement?",
    "explain_prompt": "Please explain your ratings in a few words.",
}

FORCED_CHOICE = {
    "prompt": "Which label describes the movement best?",
    "explain_prompt": "Please explain your choice in a few words.",
}

MTURK_PREVIEW = (
    "<h2>{title}</h2><p>In this task you watch short animations of a walking robot and answer "
    "questions about how it walks. It takes about 15 minutes.</p>"
    "<p><b>Accept the HIT to begin.</b></p>"
)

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


def default_config(
    gaits: list[dict[str, Any]], title: str = "How does this robot walk?", design: str = "rating"
) -> dict:
    """A complete config for these gaits (each ``{key, id, label, meaning, sentence, media...}``)."""
    if design not in DESIGNS:
        raise StudyError(f"unknown study design {design!r}; choose one of {', '.join(DESIGNS)}")
    questions: dict[str, Any] = {"rating": dict(RATING)}
    if design == "all-labels":
        questions["all_labels"] = dict(ALL_LABELS)
    elif design == "forced-choice":
        questions = {"forced_choice": dict(FORCED_CHOICE)}
    return {
        "format": CONFIG_FORMAT,
        "version": CONFIG_VERSION,
        "title": title,
        "design": design,
        "media": "animation",
        "randomize": True,
        "randomize_labels": True,
        "training": "paired" if design == "rating" else "labels",
        "consent": dict(CONSENT),
        "tutorial": [TUTORIAL[0].replace(TASKS["rating"], TASKS[design]), *TUTORIAL[1:]],
        "quiz": [dict(q) for q in QUIZ],
        **questions,
        "mturk": {"submit_to": list(MTURK_HOSTS), "preview": MTURK_PREVIEW},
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


def design(config: dict[str, Any]) -> str:
    """The config's design; a config from before designs existed is the study's ``rating``."""
    return config.get("design", "rating")


def study_labels(config: dict[str, Any]) -> list[str]:
    """The labels a viewer rates or chooses among: the study's gaits' own labels, in config order."""
    return [g["label"] for g in config["gaits"]]


def check_config(config: Any, where: str = CONFIG_NAME) -> None:
    """Raise :class:`StudyError` naming the first field that is missing or malformed."""
    _need(isinstance(config, dict), where, "the config must be a JSON object")
    _need(config.get("format") == CONFIG_FORMAT, where, f'"format" must be "{CONFIG_FORMAT}"')
    _need(config.get("media") in MEDIA, where, f'"media" must be one of {", ".join(MEDIA)}')
    _need(design(config) in DESIGNS, where, f'"design" must be one of {", ".join(DESIGNS)}')
    training = config.get("training", "paired")
    _need(training in TRAINING, where, f'"training" must be one of {", ".join(TRAINING)}')
    _check_gaits(config.get("gaits"), where)
    n = len(config["gaits"])
    _need(design(config) == "rating" or n >= 2, where, f"a {design(config)} study needs 2+ gaits")
    for i, q in enumerate(config.get("quiz") or []):
        _check_choice(q, f'{where}: "quiz"[{i}]')
    _check_attention(config.get("attention_checks") or [], n, where)
    for i, d in enumerate(config.get("demographics") or []):
        at = f'{where}: "demographics"[{i}]'
        _need(isinstance(d, dict) and isinstance(d.get("id"), str), at, 'missing "id"')
        _need(isinstance(d.get("prompt"), str), at, 'missing "prompt"')
    _check_questions(config, where)
    _check_consent(config.get("consent"), where)
    mturk = config.get("mturk", {})
    hosts = mturk.get("submit_to", MTURK_HOSTS) if isinstance(mturk, dict) else None
    ok = isinstance(hosts, list) and all(
        isinstance(h, str) and h.startswith(("https://", "http://")) for h in hosts
    )
    _need(ok, where, '"mturk"."submit_to" must list origins such as "https://www.mturk.com"')


def _check_gaits(gaits: Any, where: str) -> None:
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


def _check_attention(checks: list, n_gaits: int, where: str) -> None:
    ids = set()
    for i, c in enumerate(checks):
        at = f'{where}: "attention_checks"[{i}]'
        _check_choice(c, at)
        _need(isinstance(c.get("id"), str) and c["id"] not in ids, at, '"id" missing or repeated')
        ids.add(c["id"])
        after = c.get("after")
        ok = isinstance(after, int) and 1 <= after <= n_gaits
        _need(ok, at, f'"after" must be a rating page number 1..{n_gaits}')


def _check_questions(config: dict, where: str) -> None:
    """The gait page's question of this design."""
    if design(config) == "forced-choice":
        question = config.get("forced_choice")
        _need(isinstance(question, dict), where, '"forced_choice" must be an object')
        _need(isinstance(question.get("prompt"), str), where, '"forced_choice" needs "prompt"')
        return
    rating = config.get("rating")
    _need(isinstance(rating, dict), where, '"rating" must be an object')
    _need(rating.get("scale") == 7, where, '"rating"."scale" must be 7 (ratings run 1..7)')
    if design(config) == "all-labels":
        question = config.get("all_labels")
        _need(isinstance(question, dict), where, '"all_labels" must be an object')
        _need(isinstance(question.get("prompt"), str), where, '"all_labels" needs "prompt"')


def _check_consent(consent: Any, where: str) -> None:
    """An absent consent (a study from before consent pages) shows none; a given one is whole."""
    if consent is None:
        return
    _need(isinstance(consent, dict), where, '"consent" must be an object (or left out)')
    for field in ("text", "agree", "decline", "declined"):
        ok = isinstance(consent.get(field), str) and consent[field].strip()
        _need(ok, where, f'"consent"."{field}" must be a non-empty text')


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
