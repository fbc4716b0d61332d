"""The all-labels and forced-choice designs without a browser: analysis against scipy, statsmodels
and scikit-learn called directly on simulated studies with known answers, the server's answer
rules per design, consent, exclusion counts that agree with ``participants.csv``, the hosted
export and import per design, and bad responses files.

Simulated viewers: in a forced-choice study each picks the gait's own label with probability
``p_right``, else a label drawn uniformly; in an all-labels study each rates a gait's own label
around ``own`` and the other labels around ``other``.
"""

from __future__ import annotations

import csv
import http.client
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

sys.path.insert(0, str(Path(__file__).parent))
from study_fixtures import redesign  # noqa: E402

from gaitopt.cli import main  # noqa: E402
from gaitopt.study import (  # noqa: E402
    DESIGNS,
    Rating,
    StudyError,
    analyze_ratings,
    chart,
    import_survey,
    load_config,
    make_server,
    read_csv,
    write_csv,
)

LABELS = ["drag", "lope", "saunter", "shuffle", "skim", "stagger"]


def forced_rows(n_viewers: int, p_right: float, seed: int, labels=LABELS) -> list[Rating]:
    rng = np.random.default_rng(seed)
    rows = []
    for v in range(n_viewers):
        for g, label in enumerate(labels):
            pick = label if rng.random() < p_right else labels[rng.integers(len(labels))]
            rows.append(
                Rating(f"V{v:02d}", str(g + 1), label, None, "why", True, "forced-choice", "", pick)
            )
    return rows


def all_label_rows(n_viewers: int, seed: int, own: float = 5.5, other: float = 3.0):
    rng = np.random.default_rng(seed)
    rows = []
    for v in range(n_viewers):
        for g, label in enumerate(LABELS):
            for rated in LABELS:
                mu = own if rated == label else other
                r = int(np.clip(np.rint(rng.normal(mu, 1.3)), 1, 7))
                rows.append(
                    Rating(f"V{v:02d}", str(g + 1), label, r, "x", True, "all-labels", rated)
                )
    return rows


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# --- forced choice ---------------------------------------------------------------------------
def test_forced_choice_equals_the_libraries(tmp_path, capsys):
    from sklearn.metrics import cohen_kappa_score, confusion_matrix
    from statsmodels.stats.inter_rater import aggregate_raters, fleiss_kappa
    from statsmodels.stats.multitest import multipletests

    rows = forced_rows(30, 0.55, seed=11)
    path = write_csv(rows, tmp_path / "fc.csv")
    assert read_csv(path) == rows
    code, out, err = run(capsys, "study", "analyze", str(path), "--json")
    assert code == 0, err
    got = json.loads(out)["choice"]
    truth, chosen = [r.label for r in rows], [r.choice for r in rows]
    labels = sorted(LABELS)
    matrix = confusion_matrix(truth, chosen, labels=labels)
    assert got["labels"] == labels and got["confusion"] == matrix.tolist()
    k, n = int(np.trace(matrix)), len(rows)
    assert (got["correct"], got["n"], got["chance"]) == (k, n, 1 / 6)
    assert got["accuracy"] == pytest.approx(k / n)
    assert got["p_binom"] == pytest.approx(stats.binomtest(k, n, 1 / 6).pvalue, rel=1e-12)
    assert got["cohen_kappa"] == pytest.approx(cohen_kappa_score(truth, chosen), rel=1e-12)
    # Fleiss' kappa from the raw (gait x viewer) table through statsmodels' own aggregation
    gaits = sorted({r.gait for r in rows})
    viewers = sorted({r.participant for r in rows})
    raw = np.array(
        [[labels.index(next(r.choice for r in rows if r.gait == g and r.participant == v))
          for v in viewers] for g in gaits]
    )  # fmt: skip
    table, _ = aggregate_raters(raw, n_cat=len(labels))
    assert got["fleiss_kappa"] == pytest.approx(fleiss_kappa(table), rel=1e-12)
    # per label: recall, its binomial test, Holm over the labels, Cohen's h from its formula
    ps = []
    for i, name in enumerate(labels):
        row = got["per_label"][name]
        hits, total = int(matrix[i, i]), int(matrix[i].sum())
        assert (row["n"], row["correct"]) == (total, hits)
        assert row["recall"] == pytest.approx(hits / total)
        assert row["precision"] == pytest.approx(hits / matrix[:, i].sum())
        h = 2 * math.asin(math.sqrt(hits / total)) - 2 * math.asin(math.sqrt(1 / 6))
        assert row["h"] == pytest.approx(h, rel=1e-12)
        ps.append(stats.binomtest(hits, total, 1 / 6).pvalue)
        assert row["p"] == pytest.approx(ps[-1], rel=1e-12)
    holm = multipletests(ps, method="holm")[1]
    np.testing.assert_allclose([got["per_label"][n]["p_holm"] for n in labels], holm, rtol=1e-12)
    # each viewer's accuracy against chance: one value per viewer, so viewers are independent
    acc = [np.mean([r.choice == r.label for r in rows if r.participant == v]) for v in viewers]
    t = stats.ttest_1samp(acc, 1 / 6)
    assert got["viewers"]["n"] == 30
    assert got["viewers"]["p_t"] == pytest.approx(t.pvalue, rel=1e-12)
    w = stats.wilcoxon(np.array(acc) - 1 / 6, zero_method="zsplit")
    assert got["viewers"]["p_w"] == pytest.approx(w.pvalue, rel=1e-12)


def test_viewers_choosing_at_random_are_at_chance():
    """40 viewers choosing uniformly among 6 labels: accuracy near 1/6, nothing significant."""
    analysis = analyze_ratings(forced_rows(40, 0.0, seed=5))
    c = analysis.choice
    assert c.n == 240 and abs(c.accuracy - 1 / 6) < 0.05
    assert c.ci95[0] < 1 / 6 < c.ci95[1]
    assert c.p_binom > 0.05 and c.viewers.p_t > 0.05
    assert abs(c.cohen_kappa) < 0.1 and abs(c.fleiss_kappa) < 0.1
    assert all(row["p_holm"] > 0.05 for row in c.per_label.values())


def test_viewers_who_always_choose_right():
    c = analyze_ratings(forced_rows(12, 1.0, seed=1)).choice
    assert (c.accuracy, c.correct, c.n) == (1.0, 72, 72)
    assert c.cohen_kappa == pytest.approx(1.0) and c.fleiss_kappa == pytest.approx(1.0)
    assert np.array_equal(c.confusion, 12 * np.eye(6, dtype=int))
    assert all(row["recall"] == 1.0 and row["precision"] == 1.0 for row in c.per_label.values())
    assert c.p_binom < 1e-40


def test_forced_choice_chart(tmp_path):
    analysis = analyze_ratings(forced_rows(20, 0.6, seed=2))
    fig = chart(analysis)
    left, right = fig.axes[:2]
    (image,) = left.images
    counts = np.array(analysis.choice.confusion, dtype=float)
    np.testing.assert_allclose(image.get_array(), counts / counts.sum(axis=1, keepdims=True))
    assert image.get_clim() == (0, 1)
    recall = [analysis.choice.per_label[n]["recall"] for n in analysis.choice.labels]
    np.testing.assert_allclose([b.get_height() for b in right.patches], recall)
    (line,) = [ln for ln in right.lines if ln.get_gid() == "chance"]
    np.testing.assert_allclose(line.get_ydata(), [1 / 6, 1 / 6])
    fig.savefig(tmp_path / "fc.png")


# --- all labels ------------------------------------------------------------------------------
def test_all_labels_equals_direct_computation(tmp_path, capsys):
    from statsmodels.stats.multitest import multipletests

    rows = all_label_rows(20, seed=4)
    path = write_csv(rows, tmp_path / "al.csv")
    assert read_csv(path) == rows
    code, out, err = run(capsys, "study", "analyze", str(path), "--json")
    assert code == 0, err
    result = json.loads(out)
    assert result["design"] == "all-labels" and result["n_participants"] == 20
    ps = []
    for gait in LABELS:
        for rated in LABELS:
            values = [r.rating for r in rows if r.label == gait and r.rated == rated]
            assert result["matrix"][gait][rated] == pytest.approx(np.mean(values))
        own = np.array([r.rating for r in rows if r.label == gait and r.rated == gait], float)
        assert result["labels"][gait]["mean"] == pytest.approx(own.mean())
        assert result["labels"][gait]["p_w"] == pytest.approx(
            stats.wilcoxon(own - 4, zero_method="zsplit").pvalue, rel=1e-12
        )
        gain = []
        for v in sorted({r.participant for r in rows}):
            mine = {r.rated: r.rating for r in rows if r.label == gait and r.participant == v}
            gain.append(mine[gait] - np.mean([x for k, x in mine.items() if k != gait]))
        t = stats.ttest_1samp(gain, 0)
        adv = result["advantage"][gait]
        assert adv["mean"] == pytest.approx(np.mean(gain))
        assert adv["p_t"] == pytest.approx(t.pvalue, rel=1e-12)
        assert adv["d"] == pytest.approx(np.mean(gain) / np.std(gain, ddof=1), rel=1e-12)
        ps.append(t.pvalue)
    holm = multipletests(ps, method="holm")[1]
    np.testing.assert_allclose([result["advantage"][g]["p_t_holm"] for g in LABELS], holm)


def test_all_labels_chart_is_on_the_rating_scale():
    analysis = analyze_ratings(all_label_rows(8, seed=9))
    fig = chart(analysis)
    (image,) = fig.axes[0].images
    assert image.get_clim() == (1, 7)
    expected = [[analysis.matrix[g][k] for k in sorted(LABELS)] for g in analysis.matrix]
    np.testing.assert_allclose(image.get_array(), expected)
    bars = fig.axes[1]  # the own-label ratings (the colour bar comes after)
    assert bars.get_ylim() == (1, 7)
    tops = [b.get_y() + b.get_height() for b in bars.patches]
    np.testing.assert_allclose(tops, [analysis.labels[n].mean for n in analysis.labels])


# --- bad responses files ---------------------------------------------------------------------
HEADER = "participant,gait,label,rating,explanation,valid,design,rated,choice\n"


@pytest.mark.parametrize(
    ("text", "words"),
    [
        (HEADER + "P1,1,drag,,x,1,forced-choice,,strut\nP1,2,lope,,x,1,forced-choice,,lope\n",
         ["row 2", "chosen label 'strut'", "drag, lope"]),
        (HEADER + "P1,1,drag,5,x,1,all-labels,strut,\nP1,2,lope,5,x,1,all-labels,lope,\n",
         ["row 2", "rated label 'strut'"]),
        (HEADER + "P1,1,drag,9,x,1,all-labels,drag,\n", ["row 2", "rating '9' is outside 1..7"]),
        (HEADER + "P1,1,drag,5,x,1,all-labels,,\n", ["row 2", "empty rated"]),
        (HEADER + "P1,1,drag,5,x,1,forced-choice,,drag\n", ["row 2", "a choice, not a rating"]),
        (HEADER + "P1,1,drag,,x,1,forced-choice,,\n", ["row 2", "empty choice"]),
        (HEADER + "P1,1,drag,5,x,1,vote,,\n", ["row 2", "design 'vote'"]),
        (HEADER + "P1,1,drag,5,x,1,rating,,\nP1,2,lope,,x,1,forced-choice,,lope\n",
         ["row 3", "one study"]),
        (HEADER + "P1,1,drag,5,x,1,rating,,\nP2,1,lope,5,x,1,rating,,\n",
         ["row 3", "gait '1' has label 'lope'", "row 2"]),
        (HEADER + "P1,1,drag,5,x,1,all-labels,drag,\nP1,1,drag,6,x,1,all-labels,drag,\n",
         ["row 3", "as 'drag' again", "row 2"]),
    ],
)  # fmt: skip
def test_bad_responses_files(tmp_path, capsys, text, words):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    code, _, err = run(capsys, "study", "analyze", str(path))
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    for word in words:
        assert word in err, err


@pytest.fixture(scope="module")
def studies(tmp_path_factory, rendered_study):
    """One small study (no videos) per design (rendered once, the config per design)."""
    root = tmp_path_factory.mktemp("designs")
    return {d: redesign(rendered_study, d, root / d) for d in DESIGNS}


def test_a_responses_file_of_another_study(studies, tmp_path, capsys):
    config = load_config(studies["forced-choice"])
    gaits = config["gaits"]
    rows = [Rating("P1", str(g["id"]), g["label"], 5, "x", True) for g in gaits]
    path = write_csv(rows, tmp_path / "rating.csv")
    code, _, err = run(
        capsys, "study", "analyze", str(path), "--study", str(studies["forced-choice"])
    )
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "row 2: design 'rating' does not match the study's design 'forced-choice'" in err
    odd = [Rating("P1", "999", "drag", None, "x", True, "forced-choice", "", "drag")]
    path = write_csv(odd, tmp_path / "odd.csv")
    code, _, err = run(
        capsys, "study", "analyze", str(path), "--study", str(studies["forced-choice"])
    )
    assert code == 2 and "row 2: gait '999' is not in the study" in err
    right = [Rating("P1", str(g["id"]), g["label"], None, "x", True, "forced-choice", "", g["label"])
             for g in gaits]  # fmt: skip
    path = write_csv(right, tmp_path / "fc.csv")
    code, out, err = run(
        capsys, "study", "analyze", str(path), "--study", str(studies["forced-choice"])
    )
    assert code == 0, err and "accuracy 1.000" in out


# --- the server, per design ------------------------------------------------------------------
def request(server, path: str, body: dict):
    conn = http.client.HTTPConnection(*server.server_address[:2], timeout=30)
    conn.request("POST", path, json.dumps(body), {"Content-Type": "application/json"})
    response = conn.getresponse()
    out = json.loads(response.read())
    conn.close()
    return response.status, out


def answer(server, pid, kind, item, value):
    return request(
        server, "/api/answers", {"participant": pid, "kind": kind, "item": item, "value": value}
    )


def started(server, consent: bool | None = True, quiz: bool = True) -> dict:
    status, state = request(server, "/api/participants", {})
    assert status == 200
    pid = state["participant"]
    if consent is not None:
        assert answer(server, pid, "consent", "consent", consent)[0] == 200
    if quiz:
        value = {f"quiz{i + 1}": q["answer"] for i, q in enumerate(server.study.config["quiz"])}
        assert answer(server, pid, "quiz", "1", value)[0] == 200
    return state


@pytest.fixture
def served(studies, request_design):
    server = make_server(studies[request_design])
    server.quiet = True
    server.start()
    yield server
    server.close()


@pytest.mark.parametrize("request_design", ["all-labels"])
def test_all_labels_answers(served):
    state = started(served)
    pid, key = state["participant"], state["order"][0]
    labels = served.study.labels
    assert sorted(state["label_order"]) == sorted(labels)
    good = {name: 4 for name in labels}
    for value in (
        {"rating": 5, "explanation": "x"},  # the rating design's shape
        {"ratings": {**good, "extra": 3}, "explanation": "x"},
        {"ratings": {labels[0]: 5}, "explanation": "x"},  # not every label
        {"ratings": {**good, labels[1]: 8}, "explanation": "x"},
        {"ratings": {**good, labels[1]: 2.5}, "explanation": "x"},
        {"ratings": good, "explanation": " "},
    ):
        status, out = answer(served, pid, "rating", key, value)
        assert status == 400, (value, out)
    assert answer(served, pid, "rating", key, {"ratings": good, "explanation": "all 4"})[0] == 200


@pytest.mark.parametrize("request_design", ["forced-choice"])
def test_forced_choice_answers_and_label_orders(served):
    states = [started(served, quiz=False) for _ in range(30)]
    labels = served.study.labels
    orders = {tuple(s["label_order"]) for s in states}
    assert all(sorted(o) == sorted(labels) for o in orders) and len(orders) >= 3
    state = started(served)
    pid, key = state["participant"], state["order"][0]
    for value in ({"choice": "strut", "explanation": "x"}, {"choice": labels[0]},
                  {"rating": 5, "explanation": "x"}):  # fmt: skip
        assert answer(served, pid, "rating", key, value)[0] == 400, value
    assert answer(served, pid, "rating", key, {"choice": labels[0], "explanation": "x"})[0] == 200


@pytest.mark.parametrize("request_design", ["forced-choice"])
def test_exclusions_agree_with_participants_csv(served, studies):
    """Valid, failed check, left before any gait, declined, never answered the consent page:
    the analysis of the directory excludes exactly participants.csv's invalid rows, with reasons,
    and the table holds each participant's orders and demographics."""
    config = served.study.config
    checks = config["attention_checks"]
    before = {p["id"] for p in served.study.store.participants()}

    def finish(state, check_answer, choice=lambda g: g["label"]):
        pid = state["participant"]
        for key in state["order"]:
            g = next(x for x in config["gaits"] if x["key"] == key)
            assert (
                answer(served, pid, "rating", key, {"choice": choice(g), "explanation": "x"})[0]
                == 200
            )
        for c in checks:
            assert answer(served, pid, "check", c["id"], check_answer(c))[0] == 200
        assert answer(served, pid, "demographic", "age", "41")[0] == 200
        return pid

    good = finish(started(served), lambda c: c["answer"])
    careless = finish(started(served), lambda c: next(o for o in c["options"] if o != c["answer"]))
    left = started(served)["participant"]
    declined = started(served, consent=False, quiz=False)["participant"]
    assert answer(served, declined, "quiz", "1", {})[0] == 409
    silent = started(served, consent=None, quiz=False)["participant"]
    served.study.write_csv()
    with (studies["forced-choice"] / "participants.csv").open() as f:
        table = {r["participant"]: r for r in csv.DictReader(f) if r["participant"] not in before}
    assert set(table) == {good, careless, left, declined, silent}
    invalid = {p for p, r in table.items() if r["valid"] == "0"}
    assert invalid == {careless, left, declined, silent}
    assert (
        table[declined]["reasons"].startswith("did not consent")
        and table[declined]["consent"] == "0"
    )
    assert table[silent]["consent"] == "" and table[good]["consent"] == "1"
    assert table[left]["reasons"].endswith("(0 of 3 gaits answered)")
    store = served.study.store.participant(good)
    ids = {g["key"]: str(g["id"]) for g in config["gaits"]}
    assert table[good]["gait_order"] == " ".join(ids[k] for k in store["order"])
    assert table[good]["label_order"] == " ".join(store["label_order"])
    assert (table[good]["age"], table[good]["answered"], table[good]["quiz_attempts"]) == (
        "41",
        "3",
        "1",
    )
    from gaitopt.study import load_responses

    analysis = analyze_ratings(*load_responses(studies["forced-choice"]))
    everyone_invalid = {
        p for p, r in _all_rows(studies["forced-choice"]).items() if r["valid"] == "0"
    }
    assert set(analysis.excluded) == everyone_invalid and invalid <= everyone_invalid
    assert analysis.n_started == len(_all_rows(studies["forced-choice"]))
    assert analysis.excluded[careless] == [
        "failed attention check check1",
        "failed attention check check2",
    ]
    # --participants writes the same table
    out = studies["forced-choice"].parent / "people.csv"
    assert (
        main(["study", "analyze", str(studies["forced-choice"]), "--participants", str(out)]) == 0
    )
    assert out.read_text() == (studies["forced-choice"] / "participants.csv").read_text()


def _all_rows(study_dir: Path) -> dict[str, dict]:
    with (study_dir / "participants.csv").open() as f:
        return {r["participant"]: r for r in csv.DictReader(f)}


# --- hosted tools, per design ----------------------------------------------------------------
def test_export_and_import_forced_choice(studies, tmp_path):
    from gaitopt.study import export_survey

    study_dir = studies["forced-choice"]
    config = load_config(study_dir)
    export = export_survey(study_dir, tmp_path / "export")
    with (export / "questions.csv").open() as f:
        questions = {q["id"]: q for q in csv.DictReader(f)}
    labels = [g["label"] for g in config["gaits"]]
    for g in config["gaits"]:
        assert questions[f"{g['key']}_choice"]["options"] == "|".join(labels)
        assert f"{g['key']}_rating" not in questions
        assert f"{g['label']}_training" in questions  # the labels alone, no gait
    assert questions["consent"]["options"] == "|".join(
        [config["consent"]["agree"], config["consent"]["decline"]]
    )
    keys = [g["key"] for g in config["gaits"]]
    checks = {c["id"]: c["answer"] for c in config["attention_checks"]}
    header = ["ResponseId", "consent"] + [
        f"{k}_{p}" for k in keys for p in ("choice", "explanation")
    ]
    header += list(checks)
    people = [
        ("R1", config["consent"]["agree"], labels, checks),
        ("R2", config["consent"]["decline"], labels, checks),
        ("R3", config["consent"]["agree"], [labels[1], labels[0], labels[2]], checks),
    ]
    path = tmp_path / "hosted.csv"
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for pid, consent, chosen, ans in people:
            w.writerow(
                [pid, consent, *[x for c in chosen for x in (c.upper(), "because")], *ans.values()]
            )
    rows, reasons = import_survey(path, study_dir)
    assert reasons == {"R1": [], "R2": ["did not consent"], "R3": []}
    assert [(r.participant, r.label, r.choice, r.valid) for r in rows if r.participant == "R3"] == [
        ("R3", labels[0], labels[1], True), ("R3", labels[1], labels[0], True),
        ("R3", labels[2], labels[2], True),
    ]  # fmt: skip
    assert all(r.design == "forced-choice" and r.rating is None for r in rows)
    analysis = analyze_ratings(rows, reasons)
    assert (analysis.n_participants, analysis.n_excluded, analysis.n_started) == (2, 1, 3)
    assert analysis.choice.correct == 4
    # the same export into the rating study: one line naming the design
    with pytest.raises(StudyError, match="columns are those of a forced-choice study, but this "
                       "study's design is rating"):  # fmt: skip
        import_survey(path, studies["rating"])
    bad = path.read_text().replace("BECAUSE", "because").replace(labels[2].upper(), "strut", 1)
    path.write_text(bad)
    with pytest.raises(StudyError, match=r"row 2 field g\d+_choice: 'strut' is not one of"):
        import_survey(path, study_dir)


def test_cli_designs_match_the_package():
    from gaitopt.cli import study as cli_study

    assert cli_study.DESIGNS == DESIGNS
