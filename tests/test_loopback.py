"""The shared HTTP base of the studio and the study server (issue 25): every malformed request is a
4xx (deep JSON, huge numbers), a burst of connections is accepted and answered, a client that
stops sending is dropped, the study's config shows no server path, and its CSV files cannot run
a formula in a spreadsheet.
"""

from __future__ import annotations

import csv
import http.client
import json
import socket
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from study_fixtures import make_study  # noqa: E402

from gaitopt import loopback  # noqa: E402
from gaitopt.study import make_server as study_server  # noqa: E402
from gaitopt.study.responses import (  # noqa: E402
    Rating,
    from_spreadsheet_cell,
    read_csv,
    spreadsheet_cell,
    write_csv,
)
from viz.studio import make_server as studio_server  # noqa: E402

#: Seconds any one answer may take: a hang guard.
HANG = 60.0


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory):
    return make_study(tmp_path_factory.mktemp("study"))[0]


@pytest.fixture
def study(study_dir):
    server = study_server(study_dir)
    server.quiet = True
    server.start()
    yield server
    server.close()


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    server = studio_server("127.0.0.1", 0, library_dirs=[tmp_path_factory.mktemp("libs")])
    server.quiet = True
    server.start()
    yield server
    server.close()


def post(server, path: str, raw: bytes) -> tuple[int, dict]:
    conn = http.client.HTTPConnection(*server.server_address[:2], timeout=HANG)
    try:
        conn.request("POST", path, raw, {"Content-Type": "application/json"})
        response = conn.getresponse()
        return response.status, json.loads(response.read())
    finally:
        conn.close()


MALFORMED = {
    "30000 nested arrays": b"[" * 30000,
    "12000 nested objects": b'{"a":' * 12000,
    "a 5000-digit number": b'{"step_length": ' + b"1" * 5000 + b"}",
    "a 5000-digit float": b'{"step_length": 0.' + b"1" * 5000 + b"}",
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
@pytest.mark.parametrize("where", ["study /api/answers", "studio /api/solve"])
def test_malformed_json_is_a_400_from_both_servers(case, where, study, studio):
    server, path = (study, "/api/answers") if where.startswith("study") else (studio, "/api/solve")
    status, reply = post(server, path, MALFORMED[case])
    assert status == 400, reply
    assert "\n" not in reply["error"] and len(reply["error"]) < 500
    status, _ = post(server, path, b"{}")  # and the next request is served as usual
    assert status in (400, 404)


def test_json_depth_is_measured_outside_strings():
    assert loopback.json_depth(b'{"a": [1, {"b": "[[[[[[["}]}') == 3
    assert loopback.json_depth(b'"\\"[[["') == 0
    assert loopback.json_depth(b"") == 0
    assert loopback.parse_json(b"[" * 64 + b"]" * 64) is not None


def test_a_burst_of_answers_is_accepted_and_each_stored(study):
    """200 participants at once: on main 12-37 of them got a connection reset (backlog 5)."""
    results: list[object] = []
    lock = threading.Lock()

    def one() -> None:
        try:
            status, state = post(study, "/api/participants", b"{}")
            outcome: object = (status, state["participant"])
        except OSError as exc:
            outcome = type(exc).__name__
        with lock:
            results.append(outcome)

    threads = [threading.Thread(target=one) for _ in range(200)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(HANG)
    statuses = Counter(r[0] if isinstance(r, tuple) else r for r in results)
    assert statuses == {200: 200}, statuses
    stored = {p["id"] for p in study.study.store.participants()}
    assert {r[1] for r in results} <= stored


def test_a_client_that_stops_sending_its_body_is_dropped(study, monkeypatch):
    monkeypatch.setattr(study.RequestHandlerClass, "timeout", 1.0)
    sock = socket.create_connection(study.server_address[:2], timeout=HANG)
    try:
        sock.sendall(
            b"POST /api/answers HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            b"Content-Type: application/json\r\nContent-Length: 100\r\n\r\n{"
        )
        start = time.monotonic()
        answer = b""
        while chunk := sock.recv(4096):  # until the server closes the connection
            answer += chunk
        assert time.monotonic() - start < HANG
    finally:
        sock.close()
    assert answer.startswith(b"HTTP/1.0 408") or answer.startswith(b"HTTP/1.1 408"), answer
    assert b"did not arrive within 1 s" in answer


def test_a_silent_connection_is_closed(study, monkeypatch):
    monkeypatch.setattr(study.RequestHandlerClass, "timeout", 1.0)
    sock = socket.create_connection(study.server_address[:2], timeout=HANG)
    try:
        start = time.monotonic()
        assert sock.recv(4096) == b""  # closed, never answered: no request was made
        assert time.monotonic() - start < HANG
    finally:
        sock.close()


def test_the_study_config_shows_no_server_path(study, study_dir):
    conn = http.client.HTTPConnection(*study.server_address[:2], timeout=HANG)
    conn.request("GET", "/api/config")
    text = conn.getresponse().read().decode()
    conn.close()
    assert json.loads(text)["gaits"]
    assert "library" not in json.loads(text)
    assert str(Path(study_dir).parent) not in text and str(Path.home()) not in text


# --- CSV files ----------------------------------------------------------------------------------
FORMULAS = ['=HYPERLINK("http://x","y")', "+1+1", "-2+3", "@SUM(A1)", "\tTAB", "\rCR", "'=a"]


@pytest.mark.parametrize("text", FORMULAS)
def test_a_cell_that_begins_like_a_formula_is_written_as_text_and_read_back_as_given(text):
    cell = spreadsheet_cell(text)
    assert cell.startswith("'") and cell[1:] == text
    assert from_spreadsheet_cell(cell) == text


@pytest.mark.parametrize("text", ["fine", "-0.5", "3", "", "a=b", "'tis"])
def test_plain_text_and_numbers_are_written_as_they_are(text):
    expected = "'" + text if text.startswith("'") else text
    assert spreadsheet_cell(text) == expected
    assert from_spreadsheet_cell(spreadsheet_cell(text)) == text


def test_responses_csv_neutralises_an_explanation_that_is_a_formula(tmp_path):
    rows = [Rating("p1", "3", "drag", 5, '=HYPERLINK("http://evil","click")', True)]
    path = write_csv(rows, tmp_path / "responses.csv")
    with path.open(newline="") as f:
        cells = list(csv.DictReader(f))[0]
    assert cells["explanation"].startswith("'=")  # what a spreadsheet shows as text
    assert read_csv(path) == rows  # and what analysis reads is what the participant wrote


def test_the_served_study_writes_neutralised_csv(study, study_dir):
    status, state = post(study, "/api/participants", b'{"external": {"PROLIFIC_PID": "=cmd"}}')
    pid = state["participant"]
    if study.study.config.get("consent"):  # the study's consent page comes first
        body = {"participant": pid, "kind": "consent", "item": "consent", "value": True}
        assert post(study, "/api/answers", json.dumps(body).encode())[0] == 200
    quiz = {f"quiz{i + 1}": q["answer"] for i, q in enumerate(study.study.config["quiz"])}
    body = {"participant": pid, "kind": "quiz", "item": "1", "value": quiz}
    assert post(study, "/api/answers", json.dumps(body).encode())[0] == 200
    key = study.study.keys[0]
    value = {"rating": 4, "explanation": "=1+1"}
    body = {"participant": pid, "kind": "rating", "item": key, "value": value}
    assert post(study, "/api/answers", json.dumps(body).encode())[0] == 200
    text = (Path(study_dir) / "responses.csv").read_text()
    assert ",'=1+1," in text and ",=1+1," not in text
    participants = (Path(study_dir) / "participants.csv").read_text()
    assert "=cmd" in participants and '{""PROLIFIC_PID"": ""=cmd""}' in participants
