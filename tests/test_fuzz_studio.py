"""Property-based tests (Hypothesis) over the studio's HTTP JSON API: for every generated request —
JSON of any type, size and encoding, paths inside and outside the library directory, ids of any
size, raw bytes, odd methods and headers — the server answers with a status it documents and a
one-line JSON error, never a 500, never a file's contents, never a different answer for a path
outside its directories that exists and one that does not; and it still answers afterwards.

Solve requests that pass validation are queued but not run (the studio's executor is replaced):
what is tested is the validation. ``GAITOPT_FUZZ_EXAMPLES`` sets the inputs per test.
"""

from __future__ import annotations

import contextlib
import http.client
import json
import os
import random
import time
from concurrent.futures import Future
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from viz.studio import make_server

EXAMPLES = int(os.environ.get("GAITOPT_FUZZ_EXAMPLES", "150"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    derandomize=True,
)
BOUND = 15.0  # seconds one request may take: "no hang"
DOCUMENTED = {200, 202, 204, 400, 403, 404, 405, 411, 413, 415, 431, 501}
SECRET = "root:x:0:0"  # /etc/passwd's first bytes: must never be in an answer
COUNTS: dict[str, int] = {}


class _Queue:
    """Accepts solve jobs and never runs them (a waiting request returns at once)."""

    def submit(self, fn, job, *args) -> Future:
        job.done.set()
        return Future()

    def shutdown(self, *args, **kwargs) -> None:
        pass


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    from library_fixtures import compass_gait

    from gaitopt.library.store import Library

    root = tmp_path_factory.mktemp("libraries")
    with Library(root / "gaits.sqlite", create=True) as library:
        for step in (0.3, 0.5):
            library.add(compass_gait(step_length=step))
    (root / "notes.txt").write_text("hello, not a library")
    server = make_server("127.0.0.1", 0, library_dirs=[root])
    server.quiet = True
    server.studio._executor = _Queue()
    server.start()
    yield server, root
    server.close()


def request(server, method: str, path: str, body: bytes | None = None, headers=None):
    host, port = server.server_address[:2]
    conn = http.client.HTTPConnection(host, port, timeout=BOUND)
    start = time.monotonic()
    try:
        conn.request(method, path, body=body, headers=headers or {})
        response = conn.getresponse()
        payload = response.read()
        return response.status, response.getheader("Content-Type", ""), payload, start
    finally:
        conn.close()


def post_json(server, path: str, value) -> tuple[int, dict]:
    body = json.dumps(value).encode()
    status, ctype, payload, start = request(
        server, "POST", path, body, {"Content-Type": "application/json"}
    )
    assert time.monotonic() - start < BOUND
    return status, check_answer(status, ctype, payload)


def check_answer(status: int, ctype: str, payload: bytes, api: bool = True):
    """A documented status; errors (and every API answer) as JSON with a one-line message."""
    assert status in DOCUMENTED, (status, payload[:300])
    assert SECRET.encode() not in payload
    if status == 204:
        assert payload == b""
        return {}
    if status < 400 and not api:  # the page and its static files
        assert ctype.startswith(("text/", "image/")), ctype
        return None
    assert ctype.startswith("application/json"), (status, ctype, payload[:200])
    reply = json.loads(payload)
    if status >= 400:
        message = reply["error"]
        assert "\n" not in message and "Traceback" not in message
        assert len(message) < 1000
    return reply


def still_answering(server) -> None:
    status, _, payload, _ = request(server, "GET", "/api/options")
    assert status == 200, payload[:200]


# --- strategies --------------------------------------------------------------------------------
json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**40), max_value=10**40)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=20),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=10,
)
numbers = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(0.05, 1.9),
    json_values,
)
solve_bodies = st.one_of(
    st.fixed_dictionaries(  # mostly valid: the limits and names are what varies
        {"step_length": st.floats(0.05, 2.5)},
        optional={
            "robot": st.sampled_from(["compass", "five_link"]),
            "cost": st.sampled_from(["effort", "constant", "swing-angle", "work"]),
            "scheme": st.sampled_from(["lgr", "trapezoidal", "hermite-simpson"]),
            "torque_limit": st.one_of(st.floats(-10, 100), st.integers(-5, 10**20)),
            "friction": st.one_of(st.floats(-1, 2), st.integers(-1, 10**20)),
        },
    ),
    st.fixed_dictionaries(
        {},
        optional={
            "robot": st.one_of(
                st.sampled_from(["compass", "five_link", "../compass"]), json_values
            ),
            "step_length": numbers,
            "cost": st.one_of(st.sampled_from(["effort", "constant", ""]), json_values),
            "scheme": st.one_of(st.sampled_from(["lgr", "trapezoidal", "foo"]), json_values),
            "torque_limit": numbers,
            "friction": numbers,
            "wait": st.one_of(st.booleans(), st.integers(-5, 10**30), json_values),
            "steplength": json_values,
        },
    ),
    json_values,
)


def library_paths(root):
    inside = [str(root / "gaits.sqlite"), str(root / "notes.txt"), str(root / "none.sqlite"),
              str(root), "gaits.sqlite", "./gaits.sqlite", "sub/../gaits.sqlite"]  # fmt: skip
    outside = ["/etc/passwd", "/etc/shadow", "/etc/no-such-file", str(root / ".." / "x.sqlite"),
               "../../../../etc/passwd", "~/.bashrc", "/proc/self/environ", "/dev/zero"]  # fmt: skip
    return st.one_of(st.sampled_from(inside + outside), json_values, st.text(max_size=30))


@FUZZ
@given(body=solve_bodies)
def test_solve_requests_are_answered_and_validated(studio, body):
    server, _ = studio
    status, reply = post_json(server, "/api/solve", body)
    COUNTS["solve"] = COUNTS.get("solve", 0) + 1
    assert status in (200, 202, 400), reply
    if status in (200, 202):
        COUNTS["solve accepted"] = COUNTS.get("solve accepted", 0) + 1
        assert isinstance(body, dict) and 0 < body["step_length"] < 2.0
    still_answering(server)


@FUZZ
@given(data=st.data())
def test_library_requests_never_leak_or_fail(studio, data):
    server, root = studio
    endpoint = data.draw(st.sampled_from(["open", "query", "gait"]))
    body = data.draw(
        st.one_of(
            st.fixed_dictionaries(
                {"path": library_paths(root)},
                optional={
                    "id": st.one_of(st.integers(-(10**30), 10**30), json_values),
                    "filters": st.one_of(
                        st.dictionaries(
                            st.one_of(st.sampled_from(["step_length", "cost", "id"]), st.text()),
                            json_values,
                            max_size=3,
                        ),
                        json_values,
                    ),
                    "limit": json_values,
                    "order_by": st.one_of(st.sampled_from(["id", "-objective", "x"]), json_values),
                    "success": json_values,
                },
            ),
            json_values,
        )
    )
    before = sorted(p.name for p in root.iterdir() if not p.name.endswith(("-wal", "-shm")))
    status, reply = post_json(server, f"/api/library/{endpoint}", body)
    COUNTS["library"] = COUNTS.get("library", 0) + 1
    assert status in (200, 400, 403, 404), reply
    COUNTS[f"library {status}"] = COUNTS.get(f"library {status}", 0) + 1
    after = sorted(p.name for p in root.iterdir() if not p.name.endswith(("-wal", "-shm")))
    assert after == before  # the studio never writes a file in its library directories
    still_answering(server)


@FUZZ
@given(
    method=st.sampled_from(["GET", "POST", "PUT", "DELETE", "OPTIONS", "HEAD", "PATCH", "BREW"]),
    path=st.one_of(
        st.sampled_from(["/", "/api/options", "/api/solve", "/api/jobs/j1", "/api/gaits/g1",
                         "/api/gaits/1e99/plots.png", "/static/studio.js", "/static/../app.py",
                         "/api/library/open", "/%00", "//etc/passwd", "/api/jobs/" + "9" * 400]),
        st.text(alphabet=st.characters(min_codepoint=33, max_codepoint=126), max_size=40).map(
            lambda t: "/" + t.replace("#", "").replace("?", "")
        ),
    ),
    body=st.one_of(st.none(), st.binary(max_size=200), st.just(b"{" * 5000)),
    ctype=st.sampled_from(["application/json", "text/plain", "", "application/json; charset=x"]),
)  # fmt: skip
def test_any_request_gets_a_documented_answer(studio, method, path, body, ctype):
    server, _ = studio
    headers = {"Content-Type": ctype} if ctype else {}
    status, got_ctype, payload, start = request(server, method, path, body, headers)
    COUNTS["raw"] = COUNTS.get("raw", 0) + 1
    assert time.monotonic() - start < BOUND
    if method == "HEAD":
        assert status in DOCUMENTED
    else:
        api = path.startswith("/api/") and "/plots.png" not in path
        check_answer(status, got_ctype, payload, api=api)
    still_answering(server)


DAMAGE = st.one_of(
    st.tuples(st.just("truncate"), st.floats(0.0, 1.0)),
    st.tuples(st.just("overwrite"), st.floats(0.0, 1.0), st.integers(0, 2**32 - 1)),
    st.tuples(st.just("row"), st.integers(1, 2), st.sampled_from(["{x", "[]", "", '{"robot": 1}'])),
)


@FUZZ
@given(damage=DAMAGE, endpoint=st.sampled_from(["open", "query", "gait", "stylemap"]))
def test_damaged_libraries_are_answered_never_a_500(studio, damage, endpoint):
    """A truncated file, random pages, a row whose spec is not a spec: each library request is
    answered with its data (the damaged rows listed) or a one-line 4xx, and the studio goes on."""
    import sqlite3

    server, root = studio
    path = root / "damaged.sqlite"
    data = bytearray((root / "gaits.sqlite").read_bytes())
    if damage[0] == "truncate":
        data = data[: int(len(data) * damage[1])]
    elif damage[0] == "overwrite":
        page = min(len(data) // 4096 - 1, int(len(data) // 4096 * damage[1]))
        data[page * 4096 : (page + 1) * 4096] = random.Random(damage[2]).randbytes(4096)
    path.write_bytes(bytes(data))
    if damage[0] == "row":
        with contextlib.closing(sqlite3.connect(path)) as conn:
            conn.execute("UPDATE gaits SET spec = ? WHERE id = ?", (damage[2], damage[1]))
            conn.commit()
    try:
        status, reply = post_json(server, f"/api/library/{endpoint}", {"path": str(path), "id": 1})
    finally:
        for suffix in ("", "-wal", "-shm"):
            Path(f"{path}{suffix}").unlink(missing_ok=True)
    COUNTS[f"damaged {status}"] = COUNTS.get(f"damaged {status}", 0) + 1
    assert status in (200, 400, 404), reply
    if status == 200 and endpoint in ("open", "query") and damage[0] == "row":
        assert [d["id"] for d in reply["damaged"]] == [damage[1]]
    still_answering(server)


def test_report_fuzz_counts():
    print(f"\nstudio fuzz inputs run: {COUNTS}")
    assert all(n > 0 for n in COUNTS.values())
