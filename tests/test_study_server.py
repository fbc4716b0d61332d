"""The study server over real HTTP: what it stores, what it refuses, and what it never serves.

Traversal attempts (plain, percent-encoded, through a symlink), oversized and malformed bodies,
duplicates and out-of-range answers must each get a 4xx with a JSON reason, and the server must
serve the next request as before. Orders must be random per participant and each a permutation of
the study's gaits; a restarted server must know every participant and answer.
"""

from __future__ import annotations

import http.client
import json
import sqlite3
import sys
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from study_fixtures import redesign  # noqa: E402

from gaitopt.study import load_config, make_server  # noqa: E402
from gaitopt.study.serve import MAX_BODY  # noqa: E402


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory, rendered_study):
    return redesign(rendered_study, "rating", tmp_path_factory.mktemp("study") / "study")


@pytest.fixture
def server(study_dir):
    srv = make_server(study_dir)
    srv.quiet = True
    srv.start()
    yield srv
    srv.close()


def request(server, method: str, path: str, body=None, *, raw: bytes | None = None, headers=None):
    """(status, JSON or bytes) of one request, with the path sent exactly as given."""
    host, port = server.server_address[:2]
    conn = http.client.HTTPConnection(host, port, timeout=30)
    data = raw if raw is not None else None if body is None else json.dumps(body).encode()
    hdrs = {"Content-Type": "application/json"} if data is not None else {}
    hdrs.update(headers or {})
    conn.request(method, path, body=data, headers=hdrs)
    response = conn.getresponse()
    payload = response.read()
    conn.close()
    if response.getheader("Content-Type", "").startswith("application/json"):
        return response.status, json.loads(payload)
    return response.status, payload


def still_serving(server) -> None:
    status, page = request(server, "GET", "/")
    assert status == 200 and b"study.js" in page
    status, config = request(server, "GET", "/api/config")
    assert status == 200 and config["gaits"]


def new_participant(server) -> dict:
    status, state = request(server, "POST", "/api/participants", {})
    assert status == 200, state
    return state


def consenting_participant(server) -> dict:
    state = new_participant(server)
    status, out = answer(server, state["participant"], "consent", "consent", True)
    assert status == 200, out
    return state


def passed_participant(server) -> dict:
    state = consenting_participant(server)
    quiz = {f"quiz{i + 1}": q["answer"] for i, q in enumerate(server.study.config["quiz"])}
    status, out = answer(server, state["participant"], "quiz", "1", quiz)
    assert status == 200 and out["correct"] is True
    return state


def answer(server, pid: str, kind: str, item: str, value):
    body = {"participant": pid, "kind": kind, "item": item, "value": value}
    return request(server, "POST", "/api/answers", body)


TRAVERSALS = [
    "/../study.json",
    "/%2e%2e/study.json",
    "/static/../../study.json",
    "/static/%2e%2e/%2e%2e/responses.sqlite",
    "/media/..%2f..%2fstudy.json",
    "/responses.sqlite",
    "/study.json",
    "/..%5cstudy.json",
    "/static/vendor/LICENSE",  # inside, but not a servable type
    "/.hidden",
    "/index.html%00.js",
    "//etc/passwd",
    "/%2fetc%2fpasswd",
]


@pytest.mark.parametrize("path", TRAVERSALS)
def test_nothing_outside_www_is_served(server, path):
    status, body = request(server, "GET", path)
    assert status == 404, (path, body)
    assert "error" in body
    still_serving(server)


def test_symlink_out_of_www_is_not_followed(server, study_dir):
    link = study_dir / "www" / "media" / "leak.html"
    link.symlink_to(study_dir / "study.json")
    try:
        status, _ = request(server, "GET", "/media/leak.html")
        assert status == 404
    finally:
        link.unlink()
    still_serving(server)


def test_pages_and_media_are_served(server):
    for path, kind in (("/labels.html", b"label-table"), ("/static/study.js", b"initJsPsych")):
        status, body = request(server, "GET", path)
        assert status == 200 and kind in body
    gait = server.study.config["gaits"][0]
    status, body = request(server, "GET", "/" + gait["animation"])
    assert status == 200 and b"<html" in body[:2000].lower()


def test_config_hides_check_answers(server):
    _, config = request(server, "GET", "/api/config")
    assert config["attention_checks"]
    assert all("answer" not in c for c in config["attention_checks"])
    assert all("answer" in q for q in config["quiz"])  # the page needs them to loop the quiz


@pytest.mark.parametrize(
    ("raw", "ctype", "status"),
    [
        (b"{not json", "application/json", 400),
        (b"[1, 2]", "application/json", 400),
        (b"", "application/json", 400),
        (b"\xff\xfe", "application/json", 400),
        (b'{"participant": "x"}', "text/plain", 415),
        (b"x" * (MAX_BODY + 1), "application/json", 413),
    ],
)
def test_malformed_and_oversized_bodies(server, raw, ctype, status):
    for path in ("/api/participants", "/api/answers", "/api/complete"):
        got, body = request(server, "POST", path, raw=raw, headers={"Content-Type": ctype})
        assert got == status, (path, body)
        assert body["status"] == status
    still_serving(server)


@pytest.mark.parametrize(
    "external", [["x"], {"a": 1}, {f"k{i}": "v" for i in range(11)}, {"id": "x" * 201}]
)
def test_bad_external_ids(server, external):
    status, body = request(server, "POST", "/api/participants", {"external": external})
    assert status == 400 and "external" in body["error"]
    still_serving(server)


def test_answers_rules(server):
    pid = new_participant(server)["participant"]
    gait = server.study.config["gaits"][0]["key"]
    good = {"rating": 5, "explanation": "long strides"}
    cases = [
        ({"participant": "nobody", "kind": "rating", "item": gait, "value": good}, 404),
        ({"participant": pid, "kind": "rating", "item": gait, "value": good}, 409),  # no quiz yet
        ({"participant": pid, "kind": "vote", "item": gait, "value": good}, 400),
    ]
    for body, status in cases:
        got, out = request(server, "POST", "/api/answers", body)
        assert got == status, (body, out)
    quiz = {"quiz1": "3", "quiz2": "At the hip"}
    status, out = answer(server, pid, "quiz", "1", quiz)
    assert status == 409 and "consent page first" in out["error"]
    for bad in ("yes", 1, None):
        assert answer(server, pid, "consent", "consent", bad)[0] == 400
    assert answer(server, pid, "consent", "agree", True)[0] == 400
    assert answer(server, pid, "consent", "consent", True)[0] == 200
    assert answer(server, pid, "consent", "consent", False)[0] == 409  # given once
    assert answer(server, pid, "quiz", "1", {"quiz1": "2"})[0] == 400
    assert answer(server, pid, "quiz", "1", quiz)[1]["correct"] is False
    assert answer(server, pid, "quiz", "1", quiz)[0] == 409  # attempt 1 again
    quiz["quiz1"] = "2"
    assert answer(server, pid, "quiz", "2", quiz)[1]["correct"] is True
    bad_ratings = [
        {"rating": 0, "explanation": "x"},
        {"rating": 8, "explanation": "x"},
        {"rating": 4.5, "explanation": "x"},
        {"rating": "5", "explanation": "x"},
        {"rating": True, "explanation": "x"},
        {"rating": 5, "explanation": "   "},
        {"rating": 5},
        {"rating": 5, "explanation": "x", "extra": 1},
    ]
    for value in bad_ratings:
        assert answer(server, pid, "rating", gait, value)[0] == 400, value
    assert answer(server, pid, "rating", "g999", good)[0] == 400
    assert answer(server, pid, "rating", gait, {"rating": 5, "explanation": "y" * 6000})[0] == 413
    assert answer(server, pid, "rating", gait, good)[0] == 200
    status, out = answer(server, pid, "rating", gait, {"rating": 1, "explanation": "changed"})
    assert status == 409 and "already" in out["error"]
    check = server.study.config["attention_checks"][0]
    assert answer(server, pid, "check", check["id"], "Purple")[0] == 400
    assert answer(server, pid, "check", "nocheck", check["options"][0])[0] == 400
    assert answer(server, pid, "demographic", "gender", "Robot")[0] == 400
    assert answer(server, pid, "demographic", "age", "x" * 501)[0] == 400
    status, out = request(server, "POST", "/api/complete", {"participant": pid})
    assert status == 409 and "not finished" in out["error"]
    # the one rating stands as first given
    with sqlite3.connect(server.study.store.path) as db:
        rows = db.execute(
            "SELECT value FROM answers WHERE participant = ? AND kind = 'rating'", (pid,)
        ).fetchall()
    assert [json.loads(v) for (v,) in rows] == [good]
    still_serving(server)


def test_completion_and_restart(study_dir):
    srv = make_server(study_dir)
    srv.quiet = True
    srv.start()
    state = passed_participant(srv)
    pid = state["participant"]
    config = srv.study.config
    for key in state["order"]:
        assert answer(srv, pid, "rating", key, {"rating": 6, "explanation": "ok"})[0] == 200
    for c in config["attention_checks"]:
        assert answer(srv, pid, "check", c["id"], c["answer"])[0] == 200
    srv.close()  # a restart: every answer must still be there

    srv = make_server(study_dir)
    srv.quiet = True
    srv.start()
    try:
        status, resumed = request(srv, "POST", "/api/participants", {"participant": pid})
        assert status == 200 and resumed["participant"] == pid
        assert resumed["order"] == state["order"] and resumed["quiz_passed"]
        assert resumed["answered"]["rating"] == sorted(state["order"])
        status, done = request(srv, "POST", "/api/complete", {"participant": pid})
        assert status == 200
        code = done["completion_code"]
        assert code == srv.study.store.participant(pid)["completion_code"]
        status, again = request(srv, "POST", "/api/participants", {"participant": pid})
        assert again["completed"] and again["completion_code"] == code
        assert answer(srv, pid, "demographic", "age", "40")[0] == 409  # closed after completion
        # the cookie resumes too
        status, by_cookie = request(
            srv, "POST", "/api/participants", {}, headers={"Cookie": f"gaitopt_study={pid}"}
        )
        assert by_cookie["participant"] == pid
    finally:
        srv.close()
    rows = (study_dir / "responses.csv").read_text().splitlines()
    assert sum(1 for r in rows if r.startswith(pid)) == len(state["order"])
    # analysed from the directory, exclusions come with their reasons from the store
    from gaitopt.study import analyze_ratings, load_responses

    analysis = analyze_ratings(*load_responses(study_dir))
    from_csv = analyze_ratings(*load_responses(study_dir / "responses.csv"))
    assert analysis.to_json()["labels"] == from_csv.to_json()["labels"]
    assert analysis.n_participants == from_csv.n_participants
    # the directory knows everyone who started, so its exclusions are participants.csv's invalid
    # rows; the CSV knows only those who answered a gait's page
    import csv

    with (study_dir / "participants.csv").open() as f:
        table = list(csv.DictReader(f))
    invalid = {r["participant"] for r in table if r["valid"] == "0"}
    assert set(analysis.excluded) == invalid and analysis.n_started == len(table)
    assert set(from_csv.excluded) <= invalid and from_csv.n_started is None
    assert pid not in analysis.excluded and analysis.n_participants >= 1
    assert all(why for why in analysis.excluded.values())
    assert all(
        r.startswith(("did not", "failed")) for why in analysis.excluded.values() for r in why
    )


def test_orders_are_random_permutations(server):
    keys = sorted(g["key"] for g in server.study.config["gaits"])
    orders = [tuple(new_participant(server)["order"]) for _ in range(60)]
    assert all(sorted(o) == keys for o in orders)
    # 60 draws of 3! = 6 orders: every gait comes first for someone, and many orders occur
    # (the chance of fewer than 4 distinct orders from a uniform shuffle is below 1e-9).
    assert {o[0] for o in orders} == set(keys)
    assert len(Counter(orders)) >= 4
    ids = {new_participant(server)["participant"] for _ in range(20)}
    assert len(ids) == 20


def test_host_check(server):
    status, body = request(server, "GET", "/", headers={"Host": "evil.example"})
    assert status == 403
    still_serving(server)


def test_allowed_host_behind_a_proxy(study_dir):
    srv = make_server(study_dir, allow_hosts=["study.example.org"])
    srv.quiet = True
    srv.start()
    try:
        status, _ = request(srv, "GET", "/", headers={"Host": "study.example.org"})
        assert status == 200
        status, _ = request(srv, "GET", "/", headers={"Host": "other.example.org"})
        assert status == 403
    finally:
        srv.close()


def test_concurrent_participants_all_stored(server):
    """Answers arriving at once from many participants: every one is stored, once."""
    from concurrent.futures import ThreadPoolExecutor

    def one(n: int) -> tuple[str, int]:
        state = passed_participant(server)
        for key in state["order"]:
            value = {"rating": 1 + n % 7, "explanation": f"participant {n}"}
            status, _ = answer(server, state["participant"], "rating", key, value)
            assert status == 200
        return state["participant"], len(state["order"])

    with ThreadPoolExecutor(8) as pool:
        done = list(pool.map(one, range(16)))
    with sqlite3.connect(server.study.store.path) as db:
        for pid, n in done:
            (count,) = db.execute(
                "SELECT COUNT(*) FROM answers WHERE participant = ? AND kind = 'rating'", (pid,)
            ).fetchone()
            assert count == n


def test_answers_survive_a_killed_server(study_dir, tmp_path):
    """kill -9 of ``gaitopt study serve`` right after an answer: the answer is in the file."""
    import os
    import re
    import signal
    import subprocess

    proc = subprocess.Popen(
        [sys.executable, "-m", "gaitopt.cli", "study", "serve", str(study_dir), "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        line = proc.stdout.readline()
        url = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert url, line

        # what the helpers need of a server: its address and its study's config
        remote = SimpleNamespace(
            server_address=("127.0.0.1", int(url.group(1))),
            study=SimpleNamespace(config=load_config(study_dir)),
        )

        state = passed_participant(remote)
        key = state["order"][0]
        value = {"rating": 3, "explanation": "written before the crash"}
        assert answer(remote, state["participant"], "rating", key, value)[0] == 200
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    with sqlite3.connect(study_dir / "responses.sqlite") as db:
        rows = db.execute(
            "SELECT kind, item, value FROM answers WHERE participant = ?", (state["participant"],)
        ).fetchall()
    assert ("rating", key, json.dumps(value)) in rows
    assert {kind for kind, _, _ in rows} == {"consent", "quiz", "rating"}
