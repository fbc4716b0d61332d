"""The all-labels and forced-choice designs, consent and Mechanical Turk, in headless Chromium.

For each design two scripted viewers consent, pass the quiz, train on the labels alone (no gait is
shown beside its label), answer one page per gait in their own server-drawn order with the labels
listed in their own server-drawn order, pass the attention checks and get a completion code. The
store must then hold exactly what they typed, and ``gaitopt study analyze --json`` on the CSV the
server wrote must equal the mean-rating matrix (all-labels) or scikit-learn's confusion matrix and
kappa (forced-choice) computed directly from the typed answers. A third viewer comes from a
Mechanical Turk link: the preview shows no task and makes no participant, the accepted HIT ends by
POSTing the assignment to ``turkSubmitTo/mturk/externalSubmit`` (a local receiver here). A fourth
declines consent and is asked nothing. Needs Debian's chromium and chromium-driver and selenium.
"""

from __future__ import annotations

import csv
import http.server
import json
import sqlite3
import sys
import threading
from pathlib import Path
from urllib.parse import parse_qs, urlencode

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import test_study_browser as browser  # noqa: E402
from study_fixtures import make_study  # noqa: E402
from test_study_browser import Participant  # noqa: E402

from gaitopt.cli import main  # noqa: E402
from gaitopt.study import make_server  # noqa: E402

pytestmark = [browser.pytestmark, pytest.mark.slow]
driver = browser.driver  # the same headless Chromium fixture


class Receiver(http.server.ThreadingHTTPServer):
    """Stands in for Mechanical Turk: records each POSTed form."""

    def __init__(self):
        self.posts: list[tuple[str, dict[str, list[str]]]] = []
        super().__init__(("127.0.0.1", 0), ReceiverHandler)

    @property
    def origin(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}"


class ReceiverHandler(http.server.BaseHTTPRequestHandler):
    def do_POST(self):  # noqa: N802  (http.server's name)
        body = self.rfile.read(int(self.headers.get("Content-Length") or 0)).decode()
        self.server.posts.append((self.path, parse_qs(body)))
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.end_headers()
        self.wfile.write(b"<p id='turk-received'>received</p>")

    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def receiver():
    server = Receiver()
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server
    server.shutdown()
    server.server_close()


def serve(root: Path, design: str, receiver: Receiver):
    study_dir, _, _ = make_study(root, video=True, design=design)
    config = json.loads((study_dir / "study.json").read_text())
    config["media"] = "gif"  # as in test_study_browser: software WebGL would be slow here
    config["mturk"]["submit_to"].append(receiver.origin)
    (study_dir / "study.json").write_text(json.dumps(config))
    server = make_server(study_dir)
    server.quiet = True
    server.start()
    return study_dir, server


@pytest.fixture(scope="module")
def all_labels(tmp_path_factory, receiver):
    study_dir, server = serve(tmp_path_factory.mktemp("all"), "all-labels", receiver)
    yield study_dir, server
    server.close()


@pytest.fixture(scope="module")
def forced(tmp_path_factory, receiver):
    study_dir, server = serve(tmp_path_factory.mktemp("forced"), "forced-choice", receiver)
    yield study_dir, server
    server.close()


def through_training(p: Participant, config: dict) -> None:
    """Consent, tutorial, quiz, and the labels-only training (no gait beside a label)."""
    from selenium.webdriver.common.by import By

    p.consent()
    p.tutorial()
    p.quiz(1, [q["answer"] for q in config["quiz"]])
    for _ in range(len(config["gaits"]) + 1):
        assert not p.d.find_elements(By.CSS_SELECTOR, "#jspsych-content .gait-media")
        p.submit("#jspsych-instructions-next")


def through_the_end(p: Participant, config: dict, answers: dict, page) -> str:
    """The gait pages with the checks between them, demographics, the completion code."""
    right = {c["id"]: c["answer"] for c in config["attention_checks"]}
    order = p.order()
    for number in range(1, len(order) + 1):
        page(answers)
        for c in config["attention_checks"]:
            if c["after"] == number:
                p.check(c["id"], right[c["id"]])
    p.demographics(config, {"age": "29"})
    return p.completion_code()


def stored_answers(study_dir: Path, pid: str) -> set[tuple[str, str, str]]:
    with sqlite3.connect(study_dir / "responses.sqlite") as db:
        rows = db.execute(
            "SELECT kind, item, value FROM answers WHERE participant = ?", (pid,)
        ).fetchall()
    return {(k, i, json.dumps(json.loads(v), sort_keys=True)) for k, i, v in rows}


def check_orders(p: Participant, server) -> None:
    """Pages in the participant's gait order, labels on each page in their label order."""
    state = server.study.store.participant(p.id)
    assert p.pages == state["order"]
    assert sorted(state["label_order"]) == sorted(server.study.labels)
    assert p.labels_seen == [state["label_order"]] * len(p.pages)


def analyze_json(capsys, path: Path) -> dict:
    capsys.readouterr()
    assert main(["study", "analyze", str(path), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_all_labels_design(all_labels, driver, capsys):
    study_dir, server = all_labels
    config = server.study.config
    keys, labels = [g["key"] for g in config["gaits"]], server.study.labels
    own = {g["key"]: g["label"] for g in config["gaits"]}
    typed = {}
    for n, name in enumerate(("A", "B")):
        p = Participant(name, driver, server)
        p.open(fresh=True)
        through_training(p, config)
        # each viewer rates a gait's own label high and the others by a pattern of their own
        answers = {
            k: {
                lab: 7 - n if lab == own[k] else 1 + (i + j + n) % 4 for j, lab in enumerate(labels)
            }
            for i, k in enumerate(keys)
        }
        assert through_the_end(p, config, answers, p.rate_all)
        check_orders(p, server)
        assert stored_answers(study_dir, p.id) == p.given
        typed[p.id] = answers
    with (study_dir / "responses.csv").open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == 2 * len(keys) * len(labels)
    assert {r["design"] for r in table} == {"all-labels"}
    result = analyze_json(capsys, study_dir / "responses.csv")
    assert result["design"] == "all-labels" and result["n_participants"] == 2
    for k in keys:
        for lab in labels:
            expected = np.mean([typed[pid][k][lab] for pid in typed])
            assert result["matrix"][own[k]][lab] == pytest.approx(expected)
        gains = [
            typed[pid][k][own[k]]
            - np.mean([v for lab, v in typed[pid][k].items() if lab != own[k]])
            for pid in typed
        ]
        assert result["advantage"][own[k]]["mean"] == pytest.approx(np.mean(gains))


def test_forced_choice_design_and_mechanical_turk(forced, driver, receiver, capsys):
    from selenium.webdriver.common.by import By
    from sklearn.metrics import cohen_kappa_score, confusion_matrix

    study_dir, server = forced
    config = server.study.config
    keys, labels = [g["key"] for g in config["gaits"]], server.study.labels
    own = {g["key"]: g["label"] for g in config["gaits"]}
    truth, chosen = [], []

    # a Mechanical Turk worker previews the HIT: a description, no task, no participant
    before = len(server.study.store.participants())
    turk = {"hitId": "H1", "workerId": "W1", "turkSubmitTo": receiver.origin}
    driver.delete_all_cookies()
    driver.get(
        server.url + "?" + urlencode({"assignmentId": "ASSIGNMENT_ID_NOT_AVAILABLE", **turk})
    )
    preview = Participant("preview", driver, server).css("#mturk-preview")
    assert "Accept the HIT" in preview.text
    assert not driver.find_elements(By.CSS_SELECTOR, "#jspsych-content")
    assert len(server.study.store.participants()) == before

    codes = {}
    for name in ("A", "B", "turk"):
        p = Participant(name, driver, server)
        link = "?" + urlencode({"assignmentId": "A1", **turk}) if name == "turk" else ""
        p.open(link, fresh=True)
        through_training(p, config)
        # A always right; B mistakes the first gait for the next label; the worker right
        answers = {k: own[k] for k in keys}
        if name == "B":
            answers[keys[0]] = labels[(labels.index(own[keys[0]]) + 1) % len(labels)]
        codes[name] = through_the_end(p, config, answers, p.choose)
        check_orders(p, server)
        assert stored_answers(study_dir, p.id) == p.given
        truth += [own[k] for k in keys]
        chosen += [answers[k] for k in keys]
        if name != "turk":
            assert not driver.find_elements(By.ID, "mturk-submit")

    # (on the page still:) a link whose turkSubmitTo is not an allowed origin gets no submit form
    got = driver.execute_async_script(
        "const done = arguments[arguments.length - 1];"
        "fetch('/api/config').then((r) => r.json()).then((c) => done(turkSubmitUrl(c, "
        "new URLSearchParams('assignmentId=A2&turkSubmitTo=https://evil.example'))));"
    )
    assert got is None
    # the worker's page submits the assignment to Mechanical Turk with the completion code
    assert server.study.store.participant(p.id)["external"] == {"assignmentId": "A1", **turk}
    p.css("#mturk-submit").click()
    p.wait.until(lambda d: receiver.posts)
    path, form = receiver.posts[0]
    assert path == "/mturk/externalSubmit"
    assert form == {"assignmentId": ["A1"], "completion_code": [codes["turk"]]}

    result = analyze_json(capsys, study_dir / "responses.csv")
    choice = result["choice"]
    assert result["design"] == "forced-choice" and result["n_participants"] == 3
    assert choice["labels"] == sorted(labels)
    expected = confusion_matrix(truth, chosen, labels=sorted(labels))
    assert choice["confusion"] == expected.tolist()
    assert choice["accuracy"] == pytest.approx(8 / 9)
    assert choice["cohen_kappa"] == pytest.approx(cohen_kappa_score(truth, chosen))


def test_declined_consent_asks_nothing(forced, driver):
    from selenium.webdriver.common.by import By

    study_dir, server = forced
    p = Participant("D", driver, server)
    p.open(fresh=True)
    p.consent(agree=False)
    assert server.study.config["consent"]["declined"] in p.css("#declined").text
    p.settled()
    assert stored_answers(study_dir, p.id) == {("consent", "consent", "false")}
    driver.get("about:blank")
    p.open(f"?p={p.id}", fresh=True)  # coming back: still nothing asked
    p.css("#declined")
    assert not driver.find_elements(By.CSS_SELECTOR, "#jspsych-content")
    server.study.write_csv()
    with (study_dir / "participants.csv").open() as f:
        row = next(r for r in csv.DictReader(f) if r["participant"] == p.id)
    assert (row["consent"], row["valid"]) == ("0", "0")
    assert row["reasons"].startswith("did not consent")
