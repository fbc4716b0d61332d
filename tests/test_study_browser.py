"""A served viewer study taken end to end in headless Chromium by scripted participants.

Each consents first. One participant fails the quiz first and retries, one fails an attention
check, one stops midway and resumes (first by cookie, then by the ``?p=`` link in a fresh browser).
The answer store must
then hold exactly the answers typed, each participant's pages must follow their own server-drawn
order, validity must follow the rule (quiz passed, checks right, every gait rated), and the CSV the
server wrote, analysed by ``gaitopt study analyze --json``, must equal scipy computed directly on
the typed ratings. Needs Debian's chromium and chromium-driver and selenium (skipped without).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

sys.path.insert(0, str(Path(__file__).parent))
from study_fixtures import make_study  # noqa: E402
from test_studio import CHROME_FLAGS as STUDIO_FLAGS  # noqa: E402
from test_studio import CHROMEDRIVER, CHROMIUM  # noqa: E402  the studio's browser settings

from gaitopt.cli import main  # noqa: E402
from gaitopt.study import make_server  # noqa: E402

CHROME_FLAGS = (*STUDIO_FLAGS, "--window-size=1000,900")

pytestmark = pytest.mark.skipif(
    not (os.path.exists(CHROMIUM) and os.path.exists(CHROMEDRIVER) and shutil.which("chromium")),
    reason="needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)",
)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    study_dir, _, _ = make_study(tmp_path_factory.mktemp("study"), video=True)
    # As a researcher would: show the GIFs rather than the 3D animation (whose software-rendered
    # WebGL would make this test several times slower on a CI machine without a GPU).
    config = json.loads((study_dir / "study.json").read_text())
    config["media"] = "gif"
    (study_dir / "study.json").write_text(json.dumps(config))
    server = make_server(study_dir)
    server.quiet = True
    server.start()
    yield study_dir, server
    server.close()


@pytest.fixture(scope="module")
def driver():
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in CHROME_FLAGS:
        options.add_argument(flag)
    browser = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    yield browser
    browser.quit()


class Participant:
    """One scripted viewer: does what a person would on each page and records what they gave."""

    def __init__(self, name: str, driver, server):
        from selenium.webdriver.support.ui import WebDriverWait

        self.name, self.d, self.server = name, driver, server
        self.wait = WebDriverWait(driver, 20)
        self.given: set[tuple[str, str, str]] = set()
        self.pages: list[str] = []  # gait keys in the order their rating pages appeared
        self.labels_seen: list[list[str]] = []  # per page, the labels in the order listed
        self.id = ""

    # --- plumbing ----------------------------------------------------------------------------
    def css(self, selector: str):
        from selenium.webdriver.common.by import By
        from selenium.webdriver.support import expected_conditions as ec

        return self.wait.until(ec.element_to_be_clickable((By.CSS_SELECTOR, selector)))

    def submit(self, selector: str) -> None:
        """Click and wait until the page (the jsPsych trial) has been replaced."""
        from selenium.webdriver.common.by import By
        from selenium.webdriver.support import expected_conditions as ec

        # the trial's own element, replaced after it
        page = self.wait.until(
            ec.presence_of_element_located((By.CSS_SELECTOR, "#jspsych-content > *"))
        )
        self.css(selector).click()
        self.wait.until(ec.staleness_of(page))

    def open(self, path: str = "", fresh: bool = False) -> str:
        if fresh:
            self.d.delete_all_cookies()
        self.d.get(self.server.url + path)
        self.id = self.wait.until(
            lambda d: d.execute_script("return document.body.dataset.participant")
        )
        return self.id

    def settled(self) -> None:
        """Every answer given has been answered by the server."""
        self.wait.until(
            lambda d: d.execute_script("return document.body.dataset.pending || '0'") == "0"
        )

    def order(self) -> list[str]:
        return self.server.study.store.participant(self.id)["order"]

    # --- pages -------------------------------------------------------------------------------
    def consent(self, agree: bool = True) -> None:
        from selenium.webdriver.common.by import By

        buttons = self.wait.until(
            lambda d: d.find_elements(
                By.CSS_SELECTOR, "#jspsych-html-button-response-btngroup button"
            )
        )
        assert "Consent" in self.d.find_element(By.CSS_SELECTOR, ".consent").text
        assert len(buttons) == 2
        self.submit(
            f"#jspsych-html-button-response-btngroup button[data-choice='{0 if agree else 1}']"
        )
        self.given.add(("consent", "consent", json.dumps(agree)))

    def shown_labels(self, selector: str, attribute: str) -> list[str]:
        """The labels of this page, in the order shown."""
        from selenium.webdriver.common.by import By

        return [e.get_attribute(attribute) for e in self.d.find_elements(By.CSS_SELECTOR, selector)]

    def tutorial(self, pages: int = 3) -> None:
        for _ in range(pages):
            self.submit("#jspsych-instructions-next")

    def quiz(self, attempt: int, answers: list[str]) -> None:
        for i, answer in enumerate(answers):
            self.css(
                f'input[name="jspsych-survey-multi-choice-response-{i}"][value="{answer}"]'
            ).click()
        self.submit("#jspsych-survey-multi-choice-next")
        value = {f"quiz{i + 1}": a for i, a in enumerate(answers)}
        self.given.add(("quiz", str(attempt), json.dumps(value, sort_keys=True)))

    def retry(self) -> None:
        self.submit("#jspsych-html-button-response-btngroup button")

    def training(self, gaits: int) -> None:
        for _ in range(gaits + 1):  # an introduction, then one page per gait
            self.submit("#jspsych-instructions-next")

    def rate(self, ratings: dict[str, int]) -> str:
        key = self.css(".rating-scale").get_attribute("data-gait")
        self.pages.append(key)
        assert (
            self.d.find_element("id", "label-table-link")
            .get_attribute("href")
            .endswith("labels.html")
        )
        self.css(f'.rating-scale input[value="{ratings[key]}"]').click()
        text = f"{self.name} on {key}: it moves like that"
        self.css("textarea.explanation").send_keys(text)
        self.submit("#jspsych-survey-html-form-next")
        value = {"rating": ratings[key], "explanation": text}
        self.given.add(("rating", key, json.dumps(value, sort_keys=True)))
        return key

    def rate_all(self, ratings: dict[str, dict[str, int]]) -> str:
        """An all-labels page: every label of this gait rated, in the order the page lists them."""
        key = self.css(".all-labels").get_attribute("data-gait")
        self.pages.append(key)
        self.labels_seen.append(self.shown_labels(".all-labels .rating-scale", "data-label"))
        for name, value in ratings[key].items():
            self.css(f'.rating-scale[data-label="{name}"] input[value="{value}"]').click()
        return self._explain(key, {"ratings": ratings[key]})

    def choose(self, choices: dict[str, str]) -> str:
        """A forced-choice page: one label chosen."""
        key = self.css(".choices").get_attribute("data-gait")
        self.pages.append(key)
        self.labels_seen.append(self.shown_labels('.choices input[name="choice"]', "value"))
        self.css(f'.choices input[value="{choices[key]}"]').click()
        return self._explain(key, {"choice": choices[key]})

    def _explain(self, key: str, value: dict) -> str:
        text = f"{self.name} on {key}: it moves like that"
        self.css("textarea.explanation").send_keys(text)
        self.submit("#jspsych-survey-html-form-next")
        self.given.add(("rating", key, json.dumps({**value, "explanation": text}, sort_keys=True)))
        return key

    def check(self, check_id: str, answer: str) -> None:
        self.css(f'input[name="jspsych-survey-multi-choice-response-0"][value="{answer}"]').click()
        self.submit("#jspsych-survey-multi-choice-next")
        self.given.add(("check", check_id, json.dumps(answer)))

    def demographics(self, config: dict, values: dict[str, str]) -> None:
        from selenium.webdriver.support.ui import Select

        for d in config["demographics"]:
            value = values.get(d["id"], "")
            if value and d["options"]:
                Select(self.css(f'select[name="{d["id"]}"]')).select_by_visible_text(value)
            elif value:
                self.css(f'input[name="{d["id"]}"]').send_keys(value)
            self.given.add(("demographic", d["id"], json.dumps(value)))
        self.submit("#jspsych-survey-html-form-next")

    def completion_code(self) -> str:
        return self.css("#completion-code").text


def take_rest(p: Participant, config: dict, ratings: dict, checks: dict[str, str], page=None):
    """The gait pages from wherever the participant is, with the checks after their pages;
    ``page``: how to answer one (``p.rate`` unless given)."""
    order = p.order()
    start = len([k for k in order if any(g[0] == "rating" and g[1] == k for g in p.given)])
    for number in range(start + 1, len(order) + 1):
        (page or p.rate)(ratings)
        for c in config["attention_checks"]:
            if c["after"] == number:
                p.check(c["id"], checks[c["id"]])


@pytest.mark.slow
def test_scripted_participants(served, driver, capsys):
    study_dir, server = served
    config = server.study.config
    keys = [g["key"] for g in config["gaits"]]
    label_of = {g["key"]: g["label"] for g in config["gaits"]}
    right = {c["id"]: c["answer"] for c in config["attention_checks"]}
    wrong = {
        c["id"]: next(o for o in c["options"] if o != c["answer"])
        for c in config["attention_checks"]
    }
    good_quiz = [q["answer"] for q in config["quiz"]]
    bad_quiz = ["3", good_quiz[1]]
    people = {}

    # A: fails the quiz, retries, then does everything right.
    a = Participant("A", driver, server)
    a.open("?PROLIFIC_PID=worker-a", fresh=True)  # as a crowd platform links to a study
    a.consent()
    a.tutorial()
    a.quiz(1, bad_quiz)
    a.retry()
    a.quiz(2, good_quiz)
    a.training(len(keys))
    ratings_a = dict(zip(keys, (6, 5, 7), strict=True))
    take_rest(a, config, ratings_a, right)
    a.demographics(config, {"age": "34", "gender": "Female", "native_language": "English"})
    code_a = a.completion_code()
    people["A"] = (a, ratings_a)

    # B: fails the second attention check.
    b = Participant("B", driver, server)
    b.open(fresh=True)
    b.consent()
    b.tutorial()
    b.quiz(1, good_quiz)
    b.training(len(keys))
    ratings_b = dict(zip(keys, (2, 3, 1), strict=True))
    take_rest(b, config, ratings_b, {**right, "check2": wrong["check2"]})
    b.demographics(config, {"age": "51"})
    b.completion_code()
    people["B"] = (b, ratings_b)

    # C: rates one gait, leaves; comes back (cookie), rates one more and the check; leaves;
    # comes back in a fresh browser through the link with ?p=.
    c = Participant("C", driver, server)
    pid = c.open(fresh=True)
    c.consent()
    c.tutorial()
    c.quiz(1, good_quiz)
    c.training(len(keys))
    ratings_c = dict(zip(keys, (4, 7, 5), strict=True))
    c.rate(ratings_c)
    c.settled()
    driver.get("about:blank")
    assert c.open() == pid  # the cookie brings the same participant back, past the quiz
    c.rate(ratings_c)
    c.check("check1", right["check1"])
    c.settled()
    driver.get("about:blank")
    assert c.open(f"?p={pid}", fresh=True) == pid
    take_rest(c, config, ratings_c, right)
    c.demographics(config, {})
    code_c = c.completion_code()
    people["C"] = (c, ratings_c)
    assert code_a != code_c

    # Each participant's pages followed their own order, which covers every gait once.
    orders = []
    for p, _ in people.values():
        assert p.pages == p.order()
        assert sorted(p.pages) == sorted(keys)
        orders.append(tuple(p.order()))

    # The store holds exactly the answers given, no more, no fewer.
    with sqlite3.connect(study_dir / "responses.sqlite") as db:
        rows = db.execute("SELECT participant, kind, item, value, correct FROM answers").fetchall()
    for name, (p, _) in people.items():
        stored = {
            (k, i, json.dumps(json.loads(v), sort_keys=True))
            for pid, k, i, v, _ in rows
            if pid == p.id
        }
        assert stored == p.given, name
    quiz_a = {i: ok for pid, k, i, _, ok in rows if pid == a.id and k == "quiz"}
    assert quiz_a == {"1": 0, "2": 1}
    assert len(rows) == sum(len(p.given) for p, _ in people.values())

    # Validity as defined; the CSV the server wrote has one row per rating.
    with (study_dir / "responses.csv").open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == 3 * len(keys)
    validity = {(r["participant"]): r["valid"] for r in table}
    assert validity == {a.id: "1", b.id: "0", c.id: "1"}
    for r in table:
        p, ratings = next(v for v in people.values() if v[0].id == r["participant"])
        key = next(k for k in keys if str(config["gaits"][keys.index(k)]["id"]) == r["gait"])
        assert (r["label"], int(r["rating"])) == (label_of[key], ratings[key])

    # participants.csv: what a researcher approves crowd workers by
    with (study_dir / "participants.csv").open() as f:
        table = {r["participant"]: r for r in csv.DictReader(f)}
    assert json.loads(table[a.id]["external"]) == {"PROLIFIC_PID": "worker-a"}
    assert table[a.id]["completion_code"] == code_a and table[c.id]["completion_code"] == code_c
    assert [table[p.id]["valid"] for p in (a, b, c)] == ["1", "0", "1"]
    assert table[b.id]["reasons"] == "failed attention check check2"

    # analyze on that CSV equals scipy on the typed ratings of the valid participants.
    capsys.readouterr()
    assert main(["study", "analyze", str(study_dir / "responses.csv"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["n_participants"] == 2 and result["n_excluded"] == 1
    for key in keys:
        x = np.array([ratings_a[key], ratings_c[key]], dtype=float)
        got = result["labels"][label_of[key]]
        t = stats.ttest_1samp(x, 4.0)
        w = stats.wilcoxon(x - 4.0, zero_method="zsplit")
        lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
        assert got["n"] == 2
        np.testing.assert_allclose(
            [got["mean"], got["sd"], *got["ci95"], got["t"], got["p_t"], got["w"], got["p_w"]],
            [x.mean(), x.std(ddof=1), lo, hi, t.statistic, t.pvalue, w.statistic, w.pvalue],
            rtol=1e-12,
        )


def test_label_table_page(served, driver):
    _, server = served
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(server.url + "labels.html")
    rows = WebDriverWait(driver, 10).until(
        lambda d: d.find_elements(By.CSS_SELECTOR, "#label-table tbody tr")
    )
    table = [[td.text for td in r.find_elements(By.TAG_NAME, "td")] for r in rows]
    from gaitopt.styles import CATALOGUE

    assert table == [
        [g["label"], CATALOGUE[g["label"]].meaning, CATALOGUE[g["label"]].sentence]
        for g in server.study.config["gaits"]
    ]


def test_animation_plays_offline_from_the_server(served, driver):
    """The default media: each gait's meshcat export, served from the study, draws its scene."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    _, server = served
    gait = server.study.config["gaits"][0]
    driver.get(server.url + gait["animation"])
    canvas = WebDriverWait(driver, 20).until(lambda d: d.find_elements(By.TAG_NAME, "canvas"))
    assert canvas[0].size["width"] > 100
    failed = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert not failed, failed


def test_video_plays_in_the_browser(served, driver):
    """The MP4 render (for hosted platforms, and "media": "mp4") decodes in Chromium."""
    from selenium.webdriver.support.ui import WebDriverWait

    _, server = served
    gait = server.study.config["gaits"][0]
    driver.get(server.url + "labels.html")
    driver.execute_script(
        "const v = document.createElement('video'); v.id = 'v'; v.muted = true;"
        "v.src = arguments[0]; document.body.appendChild(v); v.play();",
        gait["mp4"],
    )
    state = WebDriverWait(driver, 20).until(
        lambda d: d.execute_script(
            "const v = document.getElementById('v');"
            "return v.readyState >= 2 && v.currentTime > 0 ? [v.videoWidth, v.videoHeight, v.duration] : null"
        )
    )
    import imageio.v3 as iio

    frames = iio.imread(server.study.dir / "www" / gait["mp4"], index=None)
    assert state[:2] == [384, 256]
    assert state[2] == pytest.approx(len(frames) / 20, abs=0.06)  # 20 frames a second
