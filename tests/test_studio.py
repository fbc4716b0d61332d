"""gaitopt studio: its JSON API over real HTTP, and the page in a real headless Chromium.

The API is checked against a direct GaitSolver solve of the same request; the page is driven as a
person would (slider, cost radio button, Solve) and what it shows is compared with the server's JSON
for that very solve. The browser tests need Debian's chromium and chromium-driver and selenium;
they are skipped, with the reason, only where those are missing.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from gaitopt.model.robot import load_robot, shipped_robots
from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.solver import GaitSolver
from viz.studio import make_server
from viz.studio.server import STATIC

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
CHROME_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)


# --- servers and requests --------------------------------------------------------------------
class Client:
    def __init__(self, server):
        self.server = server
        self.url = server.url.rstrip("/")

    def call(self, method: str, path: str, body=None, *, raw: bytes | None = None, ctype=None):
        """(status, decoded JSON or bytes, content type) of one request."""
        data = raw if raw is not None else None if body is None else json.dumps(body).encode()
        headers = {"Content-Type": ctype or "application/json"} if data is not None else {}
        req = urllib.request.Request(self.url + path, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=60) as r:
                status, payload, kind = r.status, r.read(), r.headers.get("Content-Type", "")
        except urllib.error.HTTPError as exc:
            status, payload, kind = exc.code, exc.read(), exc.headers.get("Content-Type", "")
        if kind.startswith("application/json"):
            return status, json.loads(payload), kind
        return status, payload, kind

    def get(self, path: str):
        return self.call("GET", path)[:2]

    def post(self, path: str, body):
        return self.call("POST", path, body)[:2]

    def solve(self, **request):
        status, job = self.post("/api/solve", {"wait": True, **request})
        assert status == 200, job
        assert job["state"] == "done", job
        return job

    def wait_job(self, job_id: str, timeout: float = 300.0) -> dict:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            status, job = self.get(f"/api/jobs/{job_id}")
            assert status == 200, job
            if job["state"] in ("done", "error"):
                return job
            time.sleep(0.05)
        raise AssertionError(f"job {job_id} not finished after {timeout} s")


def start_server(library=None):
    server = make_server("127.0.0.1", 0, library)
    server.quiet = True
    server.start()
    return server


@pytest.fixture
def client():
    """A fresh studio (its solvers have no warm start yet)."""
    server = start_server()
    yield Client(server)
    server.close()


@pytest.fixture(scope="module")
def library_file(tmp_path_factory):
    """A small gait library: four solved compass gaits and one failed solve."""
    from gaitopt.library.store import Library

    path = tmp_path_factory.mktemp("library") / "gaits.sqlite"
    robot = load_robot("compass")
    solver = GaitSolver(GaitProblem(robot, "lgr"))
    with Library(path, create=True) as library:
        gait = None
        for step_length in (0.3, 0.45, 0.6):
            gait = solver.solve(step_length, "effort", guess=gait)
            library.add(gait, robot)
        library.add(solver.solve(0.45, "swing-velocity", guess=gait), robot)
        library.add(solver.solve(0.5, "effort", torque_limit=0.5), robot)
    return path


@pytest.fixture(scope="module")
def shared(library_file):
    """One studio for the module's browser tests, started with --library."""
    server = start_server(library_file)
    yield Client(server)
    server.close()


# --- the API ---------------------------------------------------------------------------------
def test_options_offer_the_shipped_robots_costs_and_schemes(client):
    status, options = client.get("/api/options")
    assert status == 200
    names = [r["name"] for r in options["robots"]]
    assert names == shipped_robots() and {"compass", "five_link"} <= set(names)
    compass = options["robots"][names.index("compass")]
    assert compass["reach"] == pytest.approx(2.0) and compass["torque_limit"] == 50.0
    assert options["costs"] == ["swing-angle", "swing-velocity", "constant", "effort"]
    assert set(options["schemes"]) == {"lgr", "hermite-simpson", "trapezoidal"}
    assert options["step_length"] == {"min": 0.1, "max": 0.9, "step": 0.01, "value": 0.5}
    assert options["library_available"] is True


def test_five_link_gait_payload_names_its_joints_and_base(client):
    job = client.solve(robot="five_link", step_length=0.5, cost="effort")
    assert job["summary"]["success"]
    gait = client.get(f"/api/gaits/{job['gait_id']}")[1]
    rb = gait["robot"]
    assert rb["actuated"] == ["hip_a", "knee_a", "hip_b", "knee_b"]
    assert [rb["coordinates"][i] for i in rb["base"]] == ["base_x", "base_z", "base_pitch"]
    assert [rb["coordinates"][i] for i in rb["joints"]] == rb["actuated"]
    assert len(gait["trajectories"]["u"][0]) == 4
    assert gait["limits"]["torque"] == 150.0


@pytest.mark.parametrize(
    ("robot", "scheme", "cost"),
    [("compass", "lgr", "swing-velocity"), ("compass", "hermite-simpson", "effort")],
)
def test_solve_returns_the_same_gait_as_a_direct_solve(client, robot, scheme, cost):
    job = client.solve(robot=robot, scheme=scheme, step_length=0.42, cost=cost)
    assert job["start"] == "cold"
    direct = GaitSolver(GaitProblem(load_robot(robot), scheme)).solve(0.42, cost)
    s = job["summary"]
    assert s["success"] is direct.success is True
    assert s["step_length"] == 0.42 and s["cost_name"] == cost and s["scheme"] == scheme
    assert s["step_time"] == pytest.approx(direct.step_time, rel=1e-6)
    assert s["cost"] == pytest.approx(direct.cost, rel=1e-6, abs=1e-9)
    assert s["iterations"] == direct.iterations

    status, gait = client.get(f"/api/gaits/{job['gait_id']}")
    assert status == 200
    tr = gait["trajectories"]
    assert len(tr["times"]) == len(direct.times)
    assert tr["times"][-1] == pytest.approx(direct.step_time, rel=1e-6)
    assert max(abs(a[0] - b) for a, b in zip(tr["u"], direct.u[:, 0], strict=True)) < 1e-4
    assert gait["metrics"]["step_time"] == pytest.approx(direct.step_time, rel=1e-6)
    assert gait["limits"] == {"torque": 50.0, "friction": 0.7}
    assert gait["robot"]["actuated"] == ["hip_b"]
    assert gait["robot"]["contact_axes"] == ["x", "z"]


def _trajectories(client, job) -> dict:
    return client.get(f"/api/gaits/{job['gait_id']}")[1]["trajectories"]


def test_the_same_request_gives_the_same_gait_whatever_came_before(client):
    """History-free: TL 0.35 effort, then a swing-velocity solve, then TL 0.35 effort again is
    the same gait twice — and the gait a direct cold solve (what ``gaitopt solve`` does) gives.
    (A studio that warm-started from its last gait gave T 3.0 s, cost 1.865 after the
    swing-velocity solve; the CLI's gait is T 0.525 s, cost 1.798.)"""
    first = client.solve(step_length=0.35, cost="effort")
    between = client.solve(step_length=0.5, cost="swing-velocity")
    again = client.solve(step_length=0.35, cost="effort")
    assert between["summary"]["success"] and between["summary"]["cost_name"] == "swing-velocity"
    assert first["start"] == again["start"] == "cold"
    assert first["gait_id"] != again["gait_id"]  # solved again, not looked up
    a, b = _trajectories(client, first), _trajectories(client, again)
    for key in ("times", "q", "v", "u"):
        assert a[key] == b[key], key  # the very same numbers
    direct = GaitSolver(GaitProblem(load_robot("compass"), "lgr")).solve(0.35, "effort")
    assert again["summary"]["step_time"] == pytest.approx(direct.step_time, rel=1e-9)
    assert again["summary"]["cost"] == pytest.approx(direct.cost, rel=1e-9)
    assert again["summary"]["verified"] is bool(direct.verified) is True


@pytest.mark.slow  # five solves
def test_a_failed_cold_start_is_retried_from_the_nearest_verified_gait_of_its_family(
    client, monkeypatch
):
    """Only a cold start that does not converge is retried warm, and only from a verified gait
    of the same cost and limits (here the cold start is made to fail, to see the retry)."""
    effort_near = client.solve(step_length=0.40, cost="effort")
    client.solve(step_length=0.45, cost="effort", torque_limit=20.0)  # another family
    client.solve(step_length=0.44, cost="swing-velocity")  # another cost, nearer still
    client.solve(step_length=0.30, cost="effort")  # same family, farther
    slot = client.server.studio._slot("compass", "lgr")
    real, guesses = slot.solver.solve_spec, []

    def cold_fails(spec, guess=None, **kwargs):
        guesses.append(guess)
        gait = real(spec, guess=guess, **kwargs)
        if guess is None:  # as if IPOPT had not converged from the default guess
            gait = dataclasses.replace(gait, success=False, status="Maximum_Iter")
        return gait

    monkeypatch.setattr(slot.solver, "solve_spec", cold_fails)
    job = client.solve(step_length=0.46, cost="effort")
    assert job["start"] == f"cold, then warm from {effort_near['gait_id']}"
    assert job["summary"]["success"] and job["summary"]["verified"]
    neighbour = client.server.studio.stored(effort_near["gait_id"]).gait
    assert guesses[0] is None and guesses[1] is neighbour


BAD_REQUESTS = [
    ("POST", "/api/solve", b"{not json", None, 400, "not valid JSON"),
    ("POST", "/api/solve", b"", None, 400, "empty request body"),
    ("POST", "/api/solve", b"[1, 2]", None, 400, "JSON object"),
    ("POST", "/api/solve", b'{"step_length": 0.4}', "text/plain", 415, "application/json"),
    ("POST", "/api/solve", {"robot": "hexapod", "step_length": 0.4}, None, 400, "unknown robot 'hexapod'; choose one of bolt, compass, core_biped, core_biped_passive, five_link"),
    ("POST", "/api/solve", {"step_length": 0.4, "cost": "speed"}, None, 400, "unknown cost 'speed'; choose from swing-angle, swing-velocity, constant, effort"),
    ("POST", "/api/solve", {"step_length": 0.4, "scheme": "rk4"}, None, 400, "unknown scheme 'rk4'"),
    ("POST", "/api/solve", {"step_length": 2.5}, None, 400, "outside what 'compass' can reach"),
    ("POST", "/api/solve", {"robot": "five_link", "step_length": 1.7}, None, 400, "0 < step_length < 1.600"),
    ("POST", "/api/solve", {"step_length": -0.1}, None, 400, "outside what 'compass' can reach"),
    ("POST", "/api/solve", {"step_length": "far"}, None, 400, "step_length must be a number"),
    ("POST", "/api/solve", b'{"step_length": NaN}', None, 400, "finite"),
    ("POST", "/api/solve", {"cost": "effort"}, None, 400, "missing field 'step_length'"),
    ("POST", "/api/solve", {"step_length": 0.4, "torque_limit": -1}, None, 400, "torque_limit must be > 0"),
    ("POST", "/api/solve", {"step_length": 0.4, "steplength": 1}, None, 400, "unknown field(s) steplength"),
    ("GET", "/api/jobs/j999", None, None, 404, "no solve job 'j999'"),
    ("GET", "/api/gaits/g999", None, None, 404, "no gait 'g999'"),
    ("GET", "/api/gaits/g999/animation.html", None, None, 404, "no gait 'g999'"),
    ("GET", "/api/nothing", None, None, 404, "no such page or endpoint"),
    ("GET", "/static/../app.py", None, None, 404, "no static file"),
    ("GET", "/api/solve", None, None, 405, "takes POST"),
    ("POST", "/api/options", {}, None, 405, "takes GET"),
    ("POST", "/api/library/open", {"path": "/no/such/gaits.sqlite"}, None, 403, "inside the studio's library directories"),
    ("POST", "/api/library/open", {}, None, 400, "no library file"),
]  # fmt: skip


def test_bad_requests_get_a_4xx_json_error_naming_the_problem(client):
    for method, path, body, ctype, expected, message in BAD_REQUESTS:
        raw = body if isinstance(body, bytes) else None
        status, reply, kind = client.call(
            method, path, None if raw is not None else body, raw=raw, ctype=ctype
        )
        assert status == expected, (path, body, reply)
        assert kind.startswith("application/json"), (path, body)
        assert message in reply["error"], (path, body, reply)
    # The server still answers, and still solves.
    assert client.get("/api/options")[0] == 200
    assert client.solve(step_length=0.4)["summary"]["success"]


def test_a_foreign_host_header_is_refused(client):
    req = urllib.request.Request(client.url + "/api/options", headers={"Host": "evil.example"})
    with pytest.raises(urllib.error.HTTPError) as info:
        urllib.request.urlopen(req, timeout=10)
    assert info.value.code == 403
    assert "loopback" in json.loads(info.value.read())["error"]


def test_an_infeasible_solve_is_a_result_with_success_false(client):
    job = client.solve(step_length=0.5, cost="effort", torque_limit=0.5)
    s = job["summary"]
    assert s["success"] is False
    assert "Infeasible" in s["status"]
    status, gait = client.get(f"/api/gaits/{job['gait_id']}")
    assert status == 200 and gait["summary"]["success"] is False
    assert gait["limits"]["torque"] == 0.5
    # A failed gait is never a warm start: a solve starts cold.
    assert client.solve(step_length=0.5, cost="effort")["start"] == "cold"


def test_solves_run_in_workers_one_at_a_time_per_solver(client, monkeypatch):
    """A solve runs on a worker thread: requests are answered while it runs, and a second solve
    of the same solver waits for it. The first solve is held until the test has looked, so what
    is checked does not depend on how fast the machine is."""
    started, release = threading.Event(), threading.Event()
    solve_spec = GaitSolver.solve_spec

    def held(self, *args, **kwargs):
        if not started.is_set():
            started.set()
            assert release.wait(300), "the test never released the held solve"
        return solve_spec(self, *args, **kwargs)

    monkeypatch.setattr(GaitSolver, "solve_spec", held)
    first = client.post("/api/solve", {"step_length": 0.5, "torque_limit": 0.5})
    second = client.post("/api/solve", {"step_length": 0.5})
    assert first[0] == 202 and second[0] == 202
    assert started.wait(300), "no solve started on a worker"
    status, _ = client.get("/api/options")  # answered while the solve runs
    assert status == 200
    assert client.get(f"/api/jobs/{first[1]['id']}")[1]["state"] == "running"
    assert client.get(f"/api/jobs/{second[1]['id']}")[1]["state"] == "queued"
    release.set()
    jobs = [client.wait_job(first[1]["id"], 300), client.wait_job(second[1]["id"], 300)]
    assert [j["state"] for j in jobs] == ["done", "done"]
    first, second = sorted(jobs, key=lambda j: j["started"])
    assert second["started"] >= first["finished"] - 1e-3, "two solves of one solver overlapped"


class HeldSolves:
    """``GaitSolver.solve_spec`` patched to hold after each of its first ``count`` solves until the
    test releases it, keeping what each solve returned: what a job shows while it runs is then
    looked at at known moments, however fast the machine is."""

    def __init__(self, monkeypatch, count: int = 2):
        self.reached = [threading.Event() for _ in range(count)]
        self.release = [threading.Event() for _ in range(count)]
        self.gaits = []
        solve_spec = GaitSolver.solve_spec

        def held(solver, *args, **kwargs):
            gait = solve_spec(solver, *args, **kwargs)
            n = len(self.gaits)
            self.gaits.append(gait)
            if n < count:
                self.reached[n].set()
                assert self.release[n].wait(300), "the test never released the held solve"
            return gait

        monkeypatch.setattr(GaitSolver, "solve_spec", held)

    def wait(self, n: int):
        """The n-th solve (from 0), once it has returned and is held."""
        assert self.reached[n].wait(300), f"solve {n + 1} never ran"
        return self.gaits[n]


def test_a_running_job_carries_its_progress(client, monkeypatch):
    """While held after its first solve and after its first refinement round's solve, the job
    says which solve runs, on which mesh, at which IPOPT iteration it ended, and the worst state
    error verification found; finished, its last refinement round and that round's error."""
    holds = HeldSolves(monkeypatch)
    status, job = client.post("/api/solve", {"step_length": 0.5, "cost": "effort"})
    assert status == 202
    first = holds.wait(0)
    progress = client.get(f"/api/jobs/{job['id']}")[1]["progress"]
    assert progress["solve"] == 1 and progress["round"] == 0
    assert (progress["intervals"], progress["degree"]) == (first.spec.intervals, first.spec.degree)
    assert progress["iteration"] == first.iterations  # IPOPT's last iteration of that solve
    assert progress["max_state_error"] == first.verification["max_state_error"] > 1e-3
    assert progress["verified"] is False
    holds.release[0].set()
    second = holds.wait(1)  # the first refinement round's solve, on a finer mesh
    progress = client.get(f"/api/jobs/{job['id']}")[1]["progress"]
    assert progress["solve"] == 2 and progress["intervals"] == second.spec.intervals > 10
    assert progress["iteration"] == second.iterations
    holds.release[1].set()
    done = client.wait_job(job["id"], 300)
    record = client.get(f"/api/gaits/{done['gait_id']}")[1]["verification"]["refinement"]
    assert done["progress"]["round"] == record["rounds"] >= 1
    assert done["progress"]["max_state_error"] == record["meshes"][-1]["max_state_error"]


def test_animation_and_plot_endpoints(client):
    job = client.solve(step_length=0.45)
    status, html, kind = client.call("GET", f"/api/gaits/{job['gait_id']}/animation.html")
    assert status == 200 and kind.startswith("text/html")
    assert len(html) > 200_000
    assert not re.search(rb"<script[^>]*src=[\"']?(https?:)?//", html)
    status, png, kind = client.call("GET", f"/api/gaits/{job['gait_id']}/plots.png")
    assert status == 200 and kind == "image/png" and png.startswith(b"\x89PNG\r\n\x1a\n")
    for name in ("", "/static/studio.js", "/static/studio.css"):
        status, body, _ = client.call("GET", name or "/")
        assert status == 200 and len(body) > 1000


def test_static_page_loads_nothing_from_the_network():
    for path in STATIC.iterdir():
        text = path.read_text()
        # The only URL allowed is the SVG namespace name (an identifier, never fetched).
        urls = set(re.findall(r"(?:https?:)?//[\w.-]+\.[a-z]{2,}[^\s\"')]*", text))
        assert urls <= {"http://www.w3.org/2000/svg"}, (path.name, urls)
        assert "@import" not in text and "cdn" not in text.lower()


def test_library_api(shared, library_file):
    status, info = shared.post("/api/library/open", {"path": str(library_file)})
    assert status == 200, info
    assert (info["count"], info["successful"]) == (5, 4)
    assert info["costs"] == ["effort", "swing-velocity"]
    assert info["fields"]["step_length"] == {"min": 0.3, "max": 0.6}
    assert "cost_of_transport" in info["fields"]

    query = {"path": str(library_file), "success": True, "cost": "effort"}
    status, result = shared.post("/api/library/query", query)
    assert status == 200 and result["matched"] == 3
    query["filters"] = {"step_length": [0.4, None], "speed": [None, 100.0]}
    status, result = shared.post("/api/library/query", query)
    assert [e["step_length"] for e in result["entries"]] == [0.45, 0.6]
    times = [e["metrics"]["step_time"] for e in result["entries"]]

    status, gait = shared.post("/api/library/gait", {"path": str(library_file), "id": 2})
    assert status == 200
    assert gait["source"] == {"kind": "library", "path": str(library_file), "library_id": 2}
    assert gait["summary"]["step_time"] == pytest.approx(times[0])
    again = shared.post("/api/library/gait", {"path": str(library_file), "id": 2})[1]
    assert again["id"] == gait["id"]  # loaded once per session

    bad = [
        ({"filters": {"colour": [0, 1]}}, 400, "unknown library field 'colour'"),
        ({"filters": {"speed": [0, 1, 2]}}, 400, "a range is [lo, hi]"),
        ({"filters": "fast"}, 400, "filters must be an object"),
    ]
    for body, expected, message in bad:
        status, reply = shared.post("/api/library/query", {"path": str(library_file), **body})
        assert status == expected and message in reply["error"], reply
    status, reply = shared.post("/api/library/gait", {"path": str(library_file), "id": 99})
    assert status == 404 and "no gait with id 99" in reply["error"]
    status, reply = shared.post("/api/library/gait", {"path": str(library_file), "id": "2"})
    assert status == 400
    not_a_library = library_file.parent / "notes.txt"
    not_a_library.write_text("hello")
    status, reply = shared.post("/api/library/open", {"path": str(not_a_library)})
    assert status == 400 and "not a gait library" in reply["error"]


def test_library_tab_tolerates_a_gaitopt_without_library(client, monkeypatch):
    import viz.studio.app as app

    monkeypatch.setattr(app, "_library_module", lambda: None)
    assert client.get("/api/options")[1]["library_available"] is False
    status, reply = client.post("/api/library/open", {"path": "x.sqlite"})
    assert status == 501 and "not available" in reply["error"]


def test_cli_registers_studio_and_prints_its_url(tmp_path):
    from gaitopt.cli.commands import build_parser

    args = build_parser().parse_args(["studio", "--port", "0", "--no-browser"])
    assert (args.host, args.port, args.library, args.no_browser) == ("127.0.0.1", 0, None, True)
    assert args.func.__module__ == "gaitopt.cli.studio"

    from gaitopt.cli import main

    assert main(["studio", "--library", str(tmp_path / "none.sqlite"), "--no-browser"]) == 2

    assert "compass" in served_robots()


def served_robots(*args: str) -> list[str]:
    """``gaitopt studio --port 0 --no-browser ARGS`` run as a process: the names of the robots
    its ``/api/options`` offers (read once the URL it prints answers)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "gaitopt.cli", "studio", "--port", "0", "--no-browser", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        match = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert match, line
        with urllib.request.urlopen(match.group(0) + "api/options", timeout=60) as r:
            return [x["name"] for x in json.loads(r.read())["robots"]]
    finally:
        proc.terminate()
        proc.wait(timeout=30)


# --- the page in headless Chromium ------------------------------------------------------------
def _browser_missing() -> str | None:
    for path in (CHROMIUM, CHROMEDRIVER):
        if not os.path.exists(path):
            return f"{path} is missing (apt-get install chromium chromium-driver)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install selenium)"
    return None


browser = pytest.mark.skipif(_browser_missing() is not None, reason=str(_browser_missing()))


def make_driver(offline: bool = False):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in CHROME_FLAGS:
        options.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="studio-chromium-")
    options.add_argument(f"--user-data-dir={profile}")
    options.add_argument("--window-size=1280,860")
    if offline:
        # No route anywhere: a proxy that does not exist, no DNS.
        options.add_argument("--proxy-server=http://127.0.0.1:9")
        options.add_argument("--host-resolver-rules=MAP * ~NOTFOUND")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver._studio_profile = profile
    # Hang guards, not speed limits: software WebGL on a 2-core machine at load average 8 took
    # more than 60 s to load a page.
    driver.set_page_load_timeout(300)
    if offline:
        driver.execute_cdp_cmd("Network.enable", {})
        driver.execute_cdp_cmd(
            "Network.emulateNetworkConditions",
            {"offline": True, "latency": 0, "downloadThroughput": 0, "uploadThroughput": 0},
        )
    return driver


def quit_driver(driver) -> None:
    driver.quit()
    shutil.rmtree(driver._studio_profile, ignore_errors=True)


@pytest.fixture
def driver():
    """A browser per test: a page left drawing its animation (software WebGL) slowed the next
    test's page load past its timeout on a loaded machine."""
    d = make_driver()
    yield d
    quit_driver(d)


def wait_for(predicate, timeout: float = 300.0, what: str = "condition"):
    """Poll ``predicate`` until it is true; the timeout is a hang guard (a loaded machine solved
    and drew for more than 20 s)."""
    from selenium.common.exceptions import StaleElementReferenceException

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            value = predicate()
        except StaleElementReferenceException:  # the page redrew it: look again
            value = None
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def js_errors(driver) -> list[str]:
    return [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def check_screenshot(path: Path) -> None:
    """A real picture: a PNG of the window's size whose pixels are not all one colour."""
    data = path.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 10_000, path
    try:
        from PIL import Image
    except ImportError:
        return
    with Image.open(path) as image:
        assert image.width >= 800 and image.height >= 500, image.size
        colours = image.convert("RGB").getcolors(maxcolors=1 << 20)
        assert colours is None or len(colours) > 50, f"{path.name}: {len(colours)} colours"


def screenshot(driver, tmp_path: Path, name: str) -> Path:
    path = tmp_path / f"{name}.png"
    assert driver.save_screenshot(str(path))
    check_screenshot(path)
    shots = os.environ.get("GAITOPT_STUDIO_SCREENSHOTS")  # a folder to keep them in, if set
    if shots:
        Path(shots).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, Path(shots) / path.name)
    return path


def open_studio(driver, client: Client) -> None:
    driver.get(client.server.url)
    wait_for(lambda: driver.execute_script("return document.body.dataset.ready"), what="the page")


def click_tab(driver, name: str) -> None:
    """Click a tab. In the DOM, not through WebDriver's input pipeline: while a meshcat canvas is
    on screen, software WebGL (SwiftShader) makes each WebDriver-level click wait seconds."""
    driver.execute_script(f"document.querySelector('#tabs button[data-tab={name}]').click()")


def solve_in_page(driver, previous: str | None) -> str:
    driver.find_element("id", "solve").click()
    return wait_for(
        lambda: (
            (gid := driver.execute_script("return document.querySelector('#status-line').dataset.gaitId"))
            and gid != previous
            and gid
        ),
        what="the solve to finish in the page",
    )  # fmt: skip


def shown(driver, key: str) -> tuple[str, str]:
    cell = driver.find_element("css selector", f"#result-card td[data-key={key}]")
    return cell.get_attribute("data-value"), cell.text


@browser
@pytest.mark.slow
def test_page_solves_animates_and_plots_a_gait(driver, shared, tmp_path):
    open_studio(driver, shared)
    assert driver.find_element("css selector", "#robot").get_attribute("value") == "compass"
    slider = driver.find_element("id", "tl")
    assert [slider.get_attribute(a) for a in ("min", "max", "step")] == ["0.1", "0.9", "0.01"]
    # Move the slider as a user's drag ends: value set, then input and change events.
    driver.execute_script(
        "const s = arguments[0]; s.value = '0.42';"
        "s.dispatchEvent(new Event('input', {bubbles: true}));"
        "s.dispatchEvent(new Event('change', {bubbles: true}));",
        slider,
    )
    assert driver.find_element("id", "tl-number").get_attribute("value") == "0.42"
    driver.find_element("css selector", "input[name=cost][value=swing-velocity]").click()
    gait_id = solve_in_page(driver, None)

    status, gait = shared.get(f"/api/gaits/{gait_id}")
    assert status == 200
    s = gait["summary"]
    assert (s["step_length"], s["cost_name"], s["success"]) == (0.42, "swing-velocity", True)
    value, text = shown(driver, "step_length")
    assert float(value) == s["step_length"] and text == f"{s['step_length']:.3f} m"
    value, text = shown(driver, "step_time")
    assert float(value) == s["step_time"] and text == f"{s['step_time']:.4f} s"
    value, _ = shown(driver, "cost")
    assert float(value) == pytest.approx(s["cost"], rel=1e-12)
    assert shown(driver, "iterations")[0] == str(s["iterations"])
    assert "CONVERGED" in driver.find_element("id", "status-line").text
    assert "solved in" in driver.find_element("id", "job-state").text
    screenshot(driver, tmp_path, "studio-parameters")

    # Animation: the exported meshcat HTML of this gait, loaded in the iframe, with its canvas.
    click_tab(driver, "animation")
    frame = driver.find_element("id", "anim-frame")
    assert frame.get_attribute("src").endswith(gait["urls"]["animation"])
    wait_for(lambda: frame.get_attribute("data-loaded") == gait_id, 30, "the animation")
    driver.switch_to.frame(frame)
    try:
        canvas = wait_for(
            lambda: driver.find_elements("css selector", "canvas"), what="meshcat's canvas"
        )[0]
        assert int(canvas.get_attribute("width")) > 300
        assert driver.execute_script("return typeof viewer") == "object"
    finally:
        driver.switch_to.default_content()
    time.sleep(0.5)  # a few frames of the walk
    screenshot(driver, tmp_path, "studio-animation")

    # Results: one SVG chart per quantity, with the limits drawn, hover values.
    click_tab(driver, "results")
    panels = wait_for(
        lambda: driver.find_elements("css selector", "#plots .plot"), what="the plots"
    )
    assert [p.get_attribute("data-panel") for p in panels] == [
        "torque",
        "position",
        "velocity",
        "base",
        "force",
    ]
    assert driver.find_element("id", "plots").get_attribute("data-gait-id") == gait_id
    force = panels[-1]
    assert len(force.find_elements("css selector", "path[data-role=friction_bound]")) == 2
    assert force.find_elements("css selector", "path[data-series^='F_z']")
    torque = panels[0]
    # The ±50 N m limit is drawn when the torques come near it, else named as off scale.
    peak = max(abs(u) for row in gait["trajectories"]["u"] for u in row)
    on_scale = 1.5 * peak >= 50.0
    assert ("±50 N m limit" in torque.text) == on_scale
    assert ("limit ±50 N m, off scale" in torque.text) == (not on_scale)
    assert len(panels[2].find_elements("css selector", "circle[data-role=v_plus]")) == 2
    from selenium.webdriver.common.action_chains import ActionChains

    overlay = torque.find_element("css selector", "rect[data-role=hover]")
    ActionChains(driver).move_to_element(overlay).perform()
    tip = torque.find_element("css selector", ".tooltip")
    wait_for(tip.is_displayed, 5, "the hover tooltip")
    assert tip.text.startswith("t = ") and "hip_b:" in tip.text
    # The hovered time is one of the gait's points, and its torque is the server's value there.
    t = float(re.search(r"t = ([\d.]+)", tip.text).group(1))
    times = gait["trajectories"]["times"]
    i = min(range(len(times)), key=lambda k: abs(times[k] - t))
    assert abs(times[i] - t) < 1e-4
    shown_u = float(re.search(r"hip_b: (\S+)", tip.text).group(1))
    assert shown_u == pytest.approx(gait["trajectories"]["u"][i][0], rel=1e-3, abs=1e-3)
    screenshot(driver, tmp_path, "studio-results")

    # "Solve on every change": releasing the slider solves (cold, as every solve starts).
    click_tab(driver, "parameters")
    driver.find_element("id", "auto-solve").click()
    driver.execute_script(
        "const s = arguments[0]; s.value = '0.44';"
        "s.dispatchEvent(new Event('input', {bubbles: true}));"
        "s.dispatchEvent(new Event('change', {bubbles: true}));",
        slider,
    )
    new_id = wait_for(
        lambda: (
            (gid := driver.find_element("id", "status-line").get_attribute("data-gait-id"))
            != gait_id
            and gid
        ),
        what="the automatic solve",
    )
    status, again = shared.get(f"/api/gaits/{new_id}")
    assert again["summary"]["step_length"] == 0.44 and again["source"]["start"] == "cold"
    assert shown(driver, "start")[1] == "cold"
    driver.find_element("id", "auto-solve").click()
    assert not js_errors(driver)


@browser
@pytest.mark.slow
def test_page_shows_a_solves_progress_as_it_runs(monkeypatch):
    """The page's job line follows a solve held at two known moments: after its first solve (mesh,
    IPOPT iterations, state error) and after its first refinement round's solve, then the end.
    A browser of its own: the module's may still be drawing an animation (software WebGL), which
    on a busy machine kept it from loading another server's page within the page-load timeout."""
    studio, driver = start_server(), make_driver()
    try:
        holds = HeldSolves(monkeypatch)
        open_studio(driver, Client(studio))
        line = driver.find_element("id", "job-state")
        driver.find_element("id", "solve").click()
        first = holds.wait(0)
        error = driver.execute_script(  # as the page writes it
            "return arguments[0].toExponential(1)", first.verification["max_state_error"]
        )
        expected = (
            f"solve 1 on {first.spec.intervals}×{first.spec.degree} intervals, "
            f"IPOPT iteration {first.iterations} · state error {error}"
        )
        wait_for(lambda: expected in line.text, 60, f"{expected!r} in {line.text!r}")
        holds.release[0].set()
        second = holds.wait(1)
        expected = (
            f"solve 2 on {second.spec.intervals}×{second.spec.degree} intervals, "
            f"IPOPT iteration {second.iterations}"
        )
        wait_for(lambda: expected in line.text, 60, f"{expected!r} in {line.text!r}")
        assert f"state error {error}" in line.text  # still the first solve's: this one is held
        holds.release[1].set()
        wait_for(lambda: "solved in" in line.text, 120, "the end of the solve")
        assert js_errors(driver) == []
    finally:
        for release in holds.release:
            release.set()
        quit_driver(driver)
        studio.close()


@browser
@pytest.mark.slow
def test_page_shows_an_infeasible_solve_as_such(driver, shared, tmp_path):
    open_studio(driver, shared)
    driver.find_element("css selector", "#params details summary").click()
    driver.find_element("id", "torque-limit").send_keys("0.5")
    gait_id = solve_in_page(driver, None)
    status, gait = shared.get(f"/api/gaits/{gait_id}")
    assert gait["summary"]["success"] is False
    line = driver.find_element("id", "status-line").text
    assert "INFEASIBLE" in line
    card = driver.find_element("id", "result-card").text
    assert "success = false" in card and gait["summary"]["status"] in card
    assert shown(driver, "success")[1] == "no"
    assert "did not converge" in driver.find_element("id", "job-state").text
    screenshot(driver, tmp_path, "studio-infeasible")
    click_tab(driver, "results")
    banner = driver.find_element("css selector", "#tab-results .banner.bad")
    assert "success = false" in banner.text
    assert not js_errors(driver)


@browser
@pytest.mark.slow
def test_page_library_filters_and_compares_two_gaits(driver, shared, library_file, tmp_path):
    open_studio(driver, shared)
    click_tab(driver, "library")
    rows = wait_for(
        lambda: driver.find_elements("css selector", "#lib-table tbody tr"), what="library rows"
    )
    assert driver.find_element("id", "lib-path").get_attribute("value") == str(library_file)
    assert len(rows) == 4  # successful only, by default
    lo = driver.find_element(
        "css selector", "#lib-ranges tr[data-field=step_length] input[data-bound=lo]"
    )
    lo.send_keys("0.4")
    driver.find_element("id", "lib-apply").click()
    wait_for(
        lambda: len(driver.find_elements("css selector", "#lib-table tbody tr")) == 3,
        what="the filtered rows",
    )
    ids = [
        r.get_attribute("data-id")
        for r in driver.find_elements("css selector", "#lib-table tbody tr")
    ]
    assert ids == ["2", "3", "4"]
    assert "3 of 5" in driver.find_element("id", "lib-count").text
    screenshot(driver, tmp_path, "studio-library")

    def button(entry: str, action: str):
        return driver.find_element(
            "css selector", f"#lib-table tr[data-id='{entry}'] button[data-action={action}]"
        )

    def press(entry: str, action: str) -> None:
        # A DOM click (see click_tab): two meshcat canvases are on screen from the first pick.
        driver.execute_script("arguments[0].click()", button(entry, action))
        if action in "AB":  # the table is drawn again once the gait is loaded
            wait_for(
                lambda: "picked" in button(entry, action).get_attribute("class"),
                what=f"gait {entry} picked as {action}",
            )

    press("2", "A")
    press("3", "B")
    frames = driver.find_elements("css selector", "#compare iframe")
    wait_for(lambda: all(f.get_attribute("data-loaded") for f in frames), 30, "both animations")
    for frame in frames:
        driver.switch_to.frame(frame)
        try:
            wait_for(lambda: driver.find_elements("css selector", "canvas"), what="a canvas")
        finally:
            driver.switch_to.default_content()
    a = shared.post("/api/library/gait", {"path": str(library_file), "id": 2})[1]
    b = shared.post("/api/library/gait", {"path": str(library_file), "id": 3})[1]
    cells = driver.execute_script(
        "return Array.from(document.querySelectorAll("
        "\"#compare-table tr[data-row='step time T [s]'] td\"), td => td.textContent)"
    )
    assert cells[1] == f"{a['summary']['step_time']:.4f}"
    assert cells[2] == f"{b['summary']['step_time']:.4f}"
    assert float(cells[3]) == pytest.approx(
        b["summary"]["step_time"] - a["summary"]["step_time"], rel=1e-2
    )
    driver.execute_script("document.querySelector('#compare').scrollIntoView()")
    time.sleep(0.3)
    screenshot(driver, tmp_path, "studio-library-compare")

    # Show one: it becomes the gait of the animation and results tabs.
    press("4", "show")
    wait_for(
        lambda: "library gait #4" in driver.find_element("id", "status-line").text,
        what="the library gait in the status line",
    )
    click_tab(driver, "results")
    wait_for(lambda: driver.find_elements("css selector", "#plots .plot"), what="its plots")
    assert not js_errors(driver)


@browser
@pytest.mark.slow
def test_exported_html_plays_offline_in_chromium(tmp_path):
    """viz.export_html's file, from file:// with the network cut: viewer canvas, no request out."""
    import viz

    robot = load_robot("compass")
    gait = GaitSolver(GaitProblem(robot, "lgr")).solve(0.5, "effort")
    path = viz.export_html(gait, robot, tmp_path / "walk.html")
    d = make_driver(offline=True)
    try:
        d.get_log("performance")  # drop the start page's events
        d.get(path.as_uri())
        wait_for(lambda: d.find_elements("css selector", "canvas"), what="the canvas")
        time.sleep(0.5)  # a few frames of the walk
        # One script for every check: each WebDriver command waits for a software-GL frame.
        found = d.execute_script(
            """
            const canvas = document.querySelector('canvas');
            const robot = typeof viewer === 'object' && viewer.scene_tree.find(['meshcat', 'gaitopt', 'robot']);
            const gl = canvas.getContext('webgl2') || canvas.getContext('webgl');
            return {
              width: canvas.width, height: canvas.height,
              links: robot ? Object.keys(robot.children) : [],
              webgl: !!gl,
              resources: performance.getEntriesByType('resource').map(e => e.name),
            };
            """
        )
        assert found["width"] > 300 and found["height"] > 200, found
        assert found["webgl"], "no WebGL context in headless chromium"
        assert set(found["links"]) >= {"leg_a", "leg_b"}, found["links"]
        local = ("file:", "data:", "blob:")
        assert all(r.startswith(local) for r in found["resources"]), found["resources"]
        # WebGL works headless here (SwiftShader): the picture is the walk, not a blank page.
        screenshot(d, tmp_path, "exported-offline")
        events = [json.loads(e["message"])["message"] for e in d.get_log("performance")]
        failed = [e["params"] for e in events if e["method"] == "Network.loadingFailed"]
        assert not failed, failed
        urls = [
            e["params"]["request"]["url"]
            for e in events
            if e["method"] == "Network.requestWillBeSent"
        ]
        assert urls and all(u.startswith(local) for u in urls), urls
        assert not js_errors(d)
    finally:
        quit_driver(d)


def test_screenshot_check_rejects_a_blank_picture(tmp_path):
    """The screenshot check itself: a one-colour image must fail it."""
    pil = pytest.importorskip("PIL.Image")
    blank = tmp_path / "blank.png"
    pil.new("RGB", (1400, 1000), (255, 255, 255)).save(blank)
    with pytest.raises(AssertionError):
        check_screenshot(blank)
