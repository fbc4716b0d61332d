"""gaitopt study without a browser: create, bad input, the analysis against scipy, the CSV reader,
the hosted-survey export and importer, and the videos.

Statistics are checked against scipy.stats called directly on the same ratings; the chart against
the numbers it should show; videos against the walk's own frame count and the direction it goes.
"""

from __future__ import annotations

import csv
import json
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

sys.path.insert(0, str(Path(__file__).parent))
from study_fixtures import GAITS, make_library, make_study  # noqa: E402

from gaitopt.cli import main  # noqa: E402
from gaitopt.study import (  # noqa: E402
    COLUMNS,
    Rating,
    StudyError,
    analyze_ratings,
    bar_chart,
    chart,
    import_survey,
    label_stats,
    load_config,
    read_csv,
    write_csv,
)
from gaitopt.styles import CATALOGUE  # noqa: E402


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A study with videos (and its library and gait ids)."""
    return make_study(tmp_path_factory.mktemp("made"), video=True)


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    path = tmp_path_factory.mktemp("lib") / "gaits.sqlite"
    return path, make_library(path)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# --- create ----------------------------------------------------------------------------------
def test_create_writes_a_complete_study(made):
    study_dir, library, ids = made
    config = load_config(study_dir)
    assert [(g["id"], g["label"]) for g in config["gaits"]] == [
        (i, label) for i, (_, _, label) in zip(ids, GAITS, strict=True)
    ]
    for g in config["gaits"]:
        entry = CATALOGUE[g["label"]]
        assert (g["meaning"], g["sentence"]) == (entry.meaning, entry.sentence)
        for kind in ("animation", "mp4", "gif"):
            assert (study_dir / "www" / g[kind]).stat().st_size > 1000
    www = study_dir / "www"
    for name in ("index.html", "labels.html", "static/study.js", "static/vendor/jspsych.min.js"):
        assert (www / name).is_file()
    assert (www / "media" / "robot.png").stat().st_size > 1000
    assert config["library"] == str(library.resolve())
    # the pages use only vendored scripts: nothing is fetched at run time
    index = (www / "index.html").read_text()
    assert "http://" not in index and "https://" not in index
    for src in ("jspsych.min.js", "plugin-survey-multi-choice.min.js"):
        assert f"static/vendor/{src}" in index


def test_export_for_hosted_tools(made):
    study_dir, _, _ = made
    export = study_dir / "export"
    config = load_config(study_dir)
    with (export / "questions.csv").open() as f:
        questions = list(csv.DictReader(f))
    ids = [q["id"] for q in questions]
    for g in config["gaits"]:
        assert f"{g['key']}_rating" in ids and f"{g['key']}_explanation" in ids
        row = questions[ids.index(f"{g['key']}_rating")]
        assert row["options"] == "|".join(str(i) for i in range(1, 8))
        assert row["media"] == f"videos/{g['key']}.mp4"
        assert (export / row["media"]).read_bytes() == (study_dir / "www" / g["mp4"]).read_bytes()
    for c in config["attention_checks"]:
        # the check comes right after the rating page it follows
        after = config["gaits"][c["after"] - 1]["key"]
        assert ids.index(c["id"]) == ids.index(f"{after}_explanation") + 1
    with (export / "labels.csv").open() as f:
        assert [r["label"] for r in csv.DictReader(f)] == [g["label"] for g in config["gaits"]]


def test_cli_create_from_palette_and_unverified_warning(library, tmp_path, capsys):
    path, ids = library
    with sqlite3.connect(path) as db:
        db.execute(
            "UPDATE gaits SET summary = json_set(summary, '$.verified', json('false')) WHERE id = ?",
            (ids[1],),
        )
    palette = tmp_path / "palette.json"
    palette.write_text(
        json.dumps(
            {
                "gaits": [
                    {"id": ids[0], "label": "Shuffle", "score": 0.9, "step_length": 0.3, "cost": 1},
                    {"id": ids[1], "label": "stagger", "score": 0.8, "step_length": 0.5, "cost": 2},
                ],
                "min_pairwise_distance": 0.4,
                "figure": "palette.png",
                "gallery": "palette.html",
            }
        )
    )
    out = tmp_path / "study"
    code, stdout, err = run(
        capsys, "study", "create", str(path), "--palette", str(palette), "--out", str(out),
        "--no-video",
    )  # fmt: skip
    assert code == 0, err
    assert f"gait {ids[1]} (stagger) is not verified" in err
    assert f"gait {ids[0]} (shuffle)" not in err
    config = load_config(out)
    assert [(g["id"], g["label"], g["verified"]) for g in config["gaits"]] == [
        (ids[0], "shuffle", None),
        (ids[1], "stagger", False),
    ]
    assert "mp4" not in config["gaits"][0]


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--gait", "999:drag"], ["gait id 999", "not in library"]),
        (["--gait", "{0}:strut"], ["unknown style label 'strut'", "drag"]),
        (["--gait", "{0}:drag", "--gait", "{1}:DRAG"], ["label 'drag' given twice"]),
        (["--gait", "{0}:drag", "--gait", "{0}:lope"], ["given twice"]),
        (["--gait", "drag"], ["ID:LABEL"]),
        (["--gait", "x:drag"], ["not an integer"]),
        ([], ["at least one gait"]),
        (["--palette", "missing.json"], ["no palette file"]),
        (["--gait", "{0}:drag", "--out", "{file}"], ["is a file"]),
    ],
)
def test_create_bad_input(library, tmp_path, capsys, args, words):
    path, ids = library
    (tmp_path / "a_file").touch()
    args = [a.format(*ids, file=tmp_path / "a_file") for a in args]
    out = tmp_path / "study"
    if "--out" not in args:
        args += ["--out", str(out)]
    code, _, err = run(capsys, "study", "create", str(path), *args)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gaitopt study: error:"), err
    for word in words:
        assert word in err
    assert not (out / "study.json").exists()


def test_create_refuses_to_overwrite_responses(made, library, capsys):
    study_dir, _, _ = made
    (study_dir / "responses.sqlite").touch()
    try:
        path, ids = library
        code, _, err = run(
            capsys, "study", "create", str(path), "--gait", f"{ids[0]}:drag", "--out",
            str(study_dir),
        )  # fmt: skip
        assert code == 2 and "already holds responses" in err
    finally:
        (study_dir / "responses.sqlite").unlink()


def test_a_k_palette_with_unnamed_gaits_and_missing_labels_is_read(tmp_path):
    """What ``gaitopt palette -k`` / ``--labels`` prints (a gait named null, labels missing) is
    read: the named gaits, each once, with a warning per gait or label left out."""
    from gaitopt.study.create import read_palette

    palette = tmp_path / "palette.json"
    palette.write_text(
        json.dumps(
            {
                "gaits": [
                    {"id": 3, "label": "drag", "score": 1.0, "margin": 0.9, "reason": "slow"},
                    {"id": 5, "label": None, "score": None, "margin": None, "reason": "tie: ..."},
                    {"id": 8, "label": "lope", "score": 0.7, "margin": 0.7, "reason": "long"},
                ],
                "missing": [{"label": "skim", "reason": "no verified gait fits skim"}],
                "min_pairwise_distance": 1.2,
                "figure": None,
                "gallery": None,
            }
        )
    )
    warnings: list[str] = []
    gaits = read_palette(palette, warn=warnings.append)
    assert [(g.id, g.label) for g in gaits] == [(3, "drag"), (8, "lope")]
    assert len(warnings) == 2
    assert "gait 5 has no label of its own" in warnings[0]
    assert "no gait for label 'skim'" in warnings[1]
    palette.write_text(json.dumps({"gaits": [{"id": 5, "label": None}], "missing": []}))
    with pytest.raises(ValueError, match="no gait with a label"):
        read_palette(palette, warn=warnings.append)


def test_bad_palette_and_config(tmp_path, capsys, library):
    path, _ = library
    palette = tmp_path / "p.json"
    palette.write_text(json.dumps({"gaits": [{"label": "drag"}]}))
    code, _, err = run(capsys, "study", "create", str(path), "--palette", str(palette), "--out",
                       str(tmp_path / "s"))  # fmt: skip
    assert code == 2 and '"gaits"[0] needs an "id"' in err
    study = tmp_path / "broken"
    study.mkdir()
    (study / "study.json").write_text(json.dumps({"format": "gaitopt.study", "media": "vhs"}))
    code, _, err = run(capsys, "study", "serve", str(study), "--port", "0")
    assert code == 2 and '"media" must be one of' in err


def test_serve_needs_pages(made, tmp_path, capsys):
    study = tmp_path / "config-only"
    study.mkdir()
    (study / "study.json").write_text((made[0] / "study.json").read_text())
    code, _, err = run(capsys, "study", "serve", str(study), "--port", "0")
    assert code == 2 and "has no pages" in err
    assert not (study / "responses.sqlite").exists()


# --- the interchange CSV and analysis --------------------------------------------------------
def synthetic_rows(seed: int = 3) -> tuple[list[Rating], dict[str, np.ndarray]]:
    """40 participants rating 3 labels, 5 of them invalid; the valid ratings per label."""
    rng = np.random.default_rng(seed)
    centre = {"drag": 5.2, "lope": 4.4, "skim": 3.1}
    rows, valid = [], {k: [] for k in centre}
    for p in range(40):
        ok = p % 8 != 0
        for i, (label, mu) in enumerate(centre.items()):
            r = int(np.clip(np.rint(rng.normal(mu, 1.4)), 1, 7))
            rows.append(Rating(f"P{p:02d}", str(i + 1), label, r, f"comment {p} {label}", ok))
            if ok:
                valid[label].append(r)
    return rows, {k: np.array(v, dtype=float) for k, v in valid.items()}


def test_analysis_equals_scipy(tmp_path, capsys):
    from statsmodels.stats.multitest import multipletests

    rows, valid = synthetic_rows()
    path = write_csv(rows, tmp_path / "responses.csv")
    assert read_csv(path) == rows
    figure = tmp_path / "chart.png"
    code, out, err = run(capsys, "study", "analyze", str(path), "--json", "--figure", str(figure))
    assert code == 0, err
    result = json.loads(out)
    assert {"design", "labels", "n_participants", "n_excluded", "tests"} <= set(result)
    assert result["design"] == "rating" and result["tests"]["wilcoxon_zero_method"] == "zsplit"
    assert (result["n_participants"], result["n_excluded"]) == (35, 5)
    names = sorted(valid)
    holm_t = multipletests([stats.ttest_1samp(valid[k], 4).pvalue for k in names], method="holm")
    holm_w = multipletests(
        [stats.wilcoxon(valid[k] - 4, zero_method="zsplit").pvalue for k in names], method="holm"
    )
    for i, label in enumerate(names):
        x = valid[label]
        got = result["labels"][label]
        t = stats.ttest_1samp(x, 4)
        w = stats.wilcoxon(x - 4, zero_method="zsplit")
        lo, hi = stats.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=stats.sem(x))
        # the rank-biserial correlation from scipy's one-sided statistic (R+) and n(n+1)/2
        r_plus = stats.wilcoxon(x - 4, zero_method="zsplit", alternative="greater").statistic
        r_rb = 2 * r_plus / (len(x) * (len(x) + 1) / 2) - 1
        assert got["n"] == len(x) and got["n_at_mu"] == int(np.sum(x == 4)) > 0
        np.testing.assert_allclose(
            [got["mean"], got["sd"], *got["ci95"], got["t"], got["p_t"], got["w"], got["p_w"]],
            [x.mean(), x.std(ddof=1), lo, hi, t.statistic, t.pvalue, w.statistic, w.pvalue],
            rtol=1e-12,
        )
        np.testing.assert_allclose(
            [got["d"], got["r_rb"], got["p_t_holm"], got["p_w_holm"]],
            [(x.mean() - 4) / x.std(ddof=1), r_rb, holm_t[1][i], holm_w[1][i]],
            rtol=1e-12,
        )
    assert figure.stat().st_size > 5000


def test_ratings_of_four_are_kept():
    """scipy's default Wilcoxon drops every rating of 4; the analysis keeps them (zsplit), so a
    label rated 4 by most viewers is not reported as agreed with by the few others."""
    x = np.array([4] * 9 + [5, 5, 6, 5, 6, 7, 5, 6, 5, 3, 6, 5, 5, 6, 5, 4])
    s = label_stats(x)
    assert s.n == len(x) == 25 and s.n_at_mu == 10
    dropped = stats.wilcoxon(x - 4)  # scipy's default, zero_method="wilcox"
    kept = stats.wilcoxon(x - 4, zero_method="zsplit")
    assert s.p_w == pytest.approx(kept.pvalue, rel=1e-12) and s.w == kept.statistic
    assert dropped.statistic != kept.statistic  # the 4s are ranked, not dropped
    # the rank-biserial correlation counts the 4s half for and half against the label, so it is
    # well below the one of the ratings without them
    without = label_stats(x[x != 4])
    assert without.n == 15 and s.r_rb < without.r_rb - 0.1


def test_text_report_and_chart(tmp_path, capsys):
    rows, valid = synthetic_rows()
    path = write_csv(rows, tmp_path / "r.csv")
    code, out, _ = run(capsys, "study", "analyze", str(path))
    assert code == 0
    assert "35 participants counted, 5 excluded" in out
    assert "every label's mean above 4: no" in out  # skim's ratings centre on 3
    assert "zero_method='zsplit'" in out and "Holm" in out
    assert "[7] comment" in out or "[6] comment" in out
    analysis = analyze_ratings(rows)
    svg = bar_chart(analysis, tmp_path / "c.svg").read_text()
    assert 'id="midline' in svg and 'id="bars' in svg
    # what is drawn: bars from 1 up to the means on a 1..7 axis, error bars one SD either side,
    # the midline at 4
    ax = chart(analysis).axes[0]
    assert ax.get_ylim() == (1, 7)
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels == sorted(valid)
    assert {bar.get_y() for bar in ax.patches} == {1}
    tops = [bar.get_y() + bar.get_height() for bar in ax.patches]
    np.testing.assert_allclose(tops, [valid[k].mean() for k in labels])
    (segments,) = [c for c in ax.collections if len(c.get_segments()) == len(labels)]
    spans = [(seg[0][1], seg[1][1]) for seg in segments.get_segments()]
    sds = [valid[k].std(ddof=1) for k in labels]
    np.testing.assert_allclose(spans, [(m - s, m + s) for m, s in zip(tops, sds, strict=True)])
    (midline,) = [line for line in ax.lines if line.get_gid() == "midline"]
    assert set(midline.get_ydata()) == {4.0}


def test_degenerate_ratings():
    s = label_stats([4, 4, 4])
    assert s.n == 3 and s.mean == 4 and s.sd == 0
    assert np.isnan(s.t) and np.isnan(s.w)
    assert s.to_json()["t"] is None and s.to_json()["w"] is None
    one = label_stats([6])
    assert one.n == 1 and np.isnan(one.sd) and one.to_json()["ci95"] == [None, None]


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("participant,gait,label,rating,valid\nP1,1,drag,5,1\n", ["missing column(s) explanation"]),
        ("participant,gait,rating\n", ["missing column(s) label, explanation, valid"]),
        (",".join(COLUMNS) + "\nP1,1,drag,8,x,1\n", ["row 2", "rating '8' is outside 1..7"]),
        (",".join(COLUMNS) + "\nP1,1,drag,5,x,1\nP1,2,lope,0,x,1\n", ["row 3", "rating '0'"]),
        (",".join(COLUMNS) + "\nP1,1,drag,4.5,x,1\n", ["row 2", "4.5"]),
        (",".join(COLUMNS) + "\nP1,1,drag,good,x,1\n", ["row 2", "not a number"]),
        (",".join(COLUMNS) + "\nP1,1,drag,5,x,yes\n", ["row 2", "valid 'yes'"]),
        (",".join(COLUMNS) + "\nP1,1,,5,x,1\n", ["row 2", "empty label"]),
        (",".join(COLUMNS) + "\nP1,1,drag,5,x,1\nP1,1,drag,6,y,1\n", ["row 3", "first in row 2"]),
    ],
)
def test_bad_responses_files(tmp_path, capsys, text, words):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    code, _, err = run(capsys, "study", "analyze", str(path))
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    for word in words:
        assert word in err, err


def test_missing_responses_file(tmp_path, capsys):
    code, _, err = run(capsys, "study", "analyze", str(tmp_path / "none.csv"))
    assert code == 2 and "no responses file" in err


# --- importing a hosted survey's export ------------------------------------------------------
def qualtrics_csv(path: Path, config: dict, people: list[dict]) -> Path:
    """A Qualtrics-style export: export tags, then question text and ImportId rows, then data."""
    keys = [g["key"] for g in config["gaits"]]
    checks = [c["id"] for c in config["attention_checks"]]
    header = ["ResponseId", "Finished", "quiz1", "quiz2"]
    header += [f"{k}_{part}" for k in keys for part in ("rating", "explanation")] + checks
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerow(["Response ID", "Finished"] + [f"question {h}" for h in header[2:]])
        w.writerow([json.dumps({"ImportId": h}) for h in header])
        for p in people:
            row = [p["id"], "True", *p["quiz"]]
            for k in keys:
                row += [p["ratings"].get(k, ""), f"because {p['id']} {k}"]
            row += [p["checks"][c] for c in checks]
            w.writerow(row)
    return path


def rated(keys: list[str], values: tuple[int, ...]) -> dict[str, int]:
    return dict(zip(keys[: len(values)], values, strict=True))


def test_import_hosted_export(made, tmp_path, capsys):
    study_dir, _, _ = made
    config = load_config(study_dir)
    keys = [g["key"] for g in config["gaits"]]
    right = {c["id"]: c["answer"] for c in config["attention_checks"]}
    wrong = dict(right, check1="Never")
    quiz = [q["answer"] for q in config["quiz"]]
    people = [
        {"id": "R_1", "quiz": quiz, "ratings": rated(keys, (6, 5, 7)), "checks": right},
        {"id": "R_2", "quiz": quiz, "ratings": rated(keys, (2, 4, 3)), "checks": wrong},
        {"id": "R_3", "quiz": quiz, "ratings": rated(keys[:2], (5, 6)), "checks": right},
        {"id": "R_4", "quiz": ["3", quiz[1]], "ratings": rated(keys, (7, 7, 7)), "checks": right},
    ]  # fmt: skip
    export = qualtrics_csv(tmp_path / "qualtrics.csv", config, people)
    rows, reasons = import_survey(export, study_dir)
    assert reasons == {
        "R_1": [],
        "R_2": ["failed attention check check1"],
        "R_3": ["did not finish (2 of 3 gaits rated)"],
        "R_4": ["did not pass the quiz"],
    }
    assert len(rows) == 3 + 3 + 2 + 3
    label_of = {g["key"]: g["label"] for g in config["gaits"]}
    expected = {
        (p["id"], label_of[k], r, p["id"] == "R_1") for p in people for k, r in p["ratings"].items()
    }
    assert {(r.participant, r.label, r.rating, r.valid) for r in rows} == expected
    out = tmp_path / "responses.csv"
    code, stdout, err = run(capsys, "study", "import", str(export), "--study", str(study_dir),
                            "--out", str(out))  # fmt: skip
    assert code == 0, err
    assert "11 ratings of 4 participants, 3 invalid" in stdout
    assert read_csv(out) == rows
    # a tool without Qualtrics' two extra header rows, naming participants "participant"
    lines = export.read_text().splitlines()
    plain = tmp_path / "plain.csv"
    plain.write_text("\n".join([lines[0].replace("ResponseId", "participant"), *lines[3:]]) + "\n")
    assert import_survey(plain, study_dir) == (rows, reasons)


def test_import_bad_exports(made, tmp_path, capsys):
    study_dir, _, _ = made
    config = load_config(study_dir)
    keys = [g["key"] for g in config["gaits"]]
    right = {c["id"]: c["answer"] for c in config["attention_checks"]}
    quiz = [q["answer"] for q in config["quiz"]]
    person = {"id": "R_1", "quiz": quiz, "ratings": rated(keys, (6, 9, 7)), "checks": right}
    export = qualtrics_csv(tmp_path / "q.csv", config, [person])
    with pytest.raises(StudyError, match=rf"row 4 field {keys[1]}_rating: rating '9'"):
        import_survey(export, study_dir)
    lines = export.read_text().splitlines()
    lines[0] = lines[0].replace(f"{keys[0]}_explanation", "notes")
    export.write_text("\n".join(lines) + "\n")
    code, _, err = run(capsys, "study", "import", str(export), "--study", str(study_dir), "--out",
                       str(tmp_path / "o.csv"))  # fmt: skip
    assert code == 2 and f"missing column(s) {keys[0]}_explanation" in err
    code, _, err = run(capsys, "study", "import", str(export), "--study", str(study_dir), "--out",
                       str(tmp_path / "o.csv"), "--participant-column", "worker")  # fmt: skip
    assert code == 2 and "no participant column" in err


# --- videos ----------------------------------------------------------------------------------
def test_video_shows_the_walk(tmp_path):
    import imageio.v3 as iio

    from gaitopt.model.robot import load_robot
    from viz._common import walk
    from viz.video import export_video, video_steps

    sys.path.insert(0, str(Path(__file__).parent))
    from synthetic_gaits import compass_gait

    gait, robot = compass_gait(), load_robot("compass")
    steps = video_steps(gait, 6.0)
    assert steps == 4  # 0.6 s steps: capped so the robot stays large in the picture
    n = len(walk(gait, robot, steps=steps, fps=20)[0])
    for suffix in ("mp4", "gif"):
        path = export_video(gait, robot, tmp_path / f"walk.{suffix}", fps=20)
        frames = iio.imread(path, index=None)
        assert frames.shape[0] == n and frames.shape[1:3] == (256, 384)
        # the robot (dark pixels above the ground band) moves right from first to last frame
        xs = []
        for frame in frames[[0, -1]]:
            dark = frame[:200, :, :3].astype(float).sum(axis=2) < 450
            xs.append(np.nonzero(dark)[1].mean())
        assert xs[1] - xs[0] > 100
    with pytest.raises(ValueError, match="mp4 or .gif"):
        export_video(gait, robot, tmp_path / "walk.avi")


def test_foreign_files_are_clear_errors(library, made, tmp_path, capsys):
    path, _ = library  # a gait library: SQLite, neither a CSV nor a study's answer store
    code, _, err = run(capsys, "study", "analyze", str(path))
    assert code == 2 and "not a readable CSV file" in err
    study = tmp_path / "foreign"
    study.mkdir()
    (study / "study.json").write_text((made[0] / "study.json").read_text())
    (study / "responses.sqlite").write_bytes(path.read_bytes())
    code, _, err = run(capsys, "study", "analyze", str(study))
    assert code == 2 and "is not a study's answer store" in err and "gaits" in err
