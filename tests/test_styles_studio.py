"""The style map (JSON endpoint, PNG, the library tab in headless Chromium); a studio gait's style
scores, downloads and adding it to a library."""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pandas
import pytest
from test_studio import (
    Client,
    browser,
    click_tab,
    js_errors,
    make_driver,
    open_studio,
    quit_driver,
    solve_in_page,
    start_server,
    wait_for,
)

from gaitopt.library.store import Library
from gaitopt.problem.formulation import GaitProblem
from gaitopt.results.gait import Gait
from gaitopt.solving.solver import GaitSolver
from gaitopt.styles import rules, synthesis
from gaitopt.styles.descriptors import gait_descriptors
from gaitopt.styles.palette import descriptor_matrix
from gaitopt.styles.ranking import features, gait_features
from gaitopt.styles.stylemap import style_map, style_map_png
from viz.studio.app import style_json


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    """Verified effort gaits at five step lengths and one unverified (coarse-mesh) gait."""
    path = tmp_path_factory.mktemp("stylemap") / "lib.sqlite"
    solver = GaitSolver(GaitProblem("compass", "lgr", intervals=20))
    with Library(path, create=True) as lib:
        gait = None
        for step_length in (0.2, 0.3, 0.4, 0.5, 0.6):
            gait = solver.solve(step_length, "effort", guess=gait)
            assert gait.verified
            lib.add(gait, solver.problem.robot)
        coarse = GaitSolver(GaitProblem("compass", "lgr", intervals=10)).solve(
            0.7, "effort", refine=False
        )
        assert coarse.verified is False
        lib.add(coarse)
    return path


def test_the_map_is_the_descriptors_first_principal_components(library):
    with Library(library) as lib:
        data = style_map(lib)
        rows = [features(e) for e in lib.query(verified=True)]
    assert [p["id"] for p in data["points"]] == [1, 2, 3, 4, 5]  # verified gaits only
    # Against numpy's SVD of the same standardised matrix: the same plane, up to axis signs.
    x = descriptor_matrix(rows)
    u, s, _ = np.linalg.svd(x - x.mean(axis=0), full_matrices=False)
    xy = np.array([[p["x"], p["y"]] for p in data["points"]])
    for k in range(2):
        assert abs(np.dot(xy[:, k], u[:, k] * s[k])) == pytest.approx(
            np.dot(u[:, k] * s[k], u[:, k] * s[k]), rel=1e-6
        )
    assert data["explained"][0] == pytest.approx(s[0] ** 2 / (s**2).sum(), rel=1e-6)
    for p, row in zip(data["points"], rows, strict=True):
        assert p["scores"] == {k: v.score for k, v in rules.scores(row).items()}
        fit = rules.fit(row)  # the gait's own label, or "tie" / "none": never a silent pick
        assert (p["best"], p["margin"]) == (fit.verdict, pytest.approx(fit.margin))


def test_the_map_as_a_png(library, tmp_path):
    with Library(library) as lib:
        path = style_map_png(lib, tmp_path / "map.png", color="skim")
    assert path.endswith("map.png") and (tmp_path / "map.png").stat().st_size > 10_000


@pytest.fixture(scope="module")
def server(library):
    s = start_server(library)
    yield Client(s)
    s.close()


def test_stylemap_endpoint(server, library):
    status, data = server.post("/api/library/stylemap", {"path": str(library)})
    assert status == 200
    with Library(library) as lib:
        direct = style_map(lib)["points"]
    assert [(p["id"], p["best"]) for p in data["points"]] == [(p["id"], p["best"]) for p in direct]
    assert [p["x"] for p in data["points"]] == pytest.approx([p["x"] for p in direct])
    empty = library.parent / "empty.sqlite"  # the studio opens libraries in its directory only
    Library(empty, create=True).close()
    status, reply = server.post("/api/library/stylemap", {"path": str(empty)})
    assert status == 400 and "no verified gaits in" in reply["error"]


@browser
def test_page_shows_the_style_map_and_a_click_shows_the_gait(server):
    driver = make_driver()
    try:
        open_studio(driver, server)
        click_tab(driver, "library")
        dots = wait_for(
            lambda: driver.find_elements("css selector", "#stylemap circle.map-point"),
            what="the style map's points",
        )
        assert sorted(int(d.get_attribute("data-id")) for d in dots) == [1, 2, 3, 4, 5]
        assert "5 verified gaits" in driver.find_element("id", "stylemap-info").text
        driver.execute_script(
            "arguments[0].dispatchEvent(new MouseEvent('click', {bubbles: true}))", dots[2]
        )
        wait_for(
            lambda: "library gait #" in driver.find_element("id", "status-line").text,
            what="the clicked gait to be shown",
        )
        assert (
            f"#{dots[2].get_attribute('data-id')}" in driver.find_element("id", "status-line").text
        )
        assert not js_errors(driver)
    finally:
        quit_driver(driver)


# --- a studio gait: style scores, downloads, into a library ----------------------------------
@pytest.fixture(scope="module")
def solved(server):
    """A verified effort gait of the studio session (TL 0.3)."""
    job = server.solve(step_length=0.3, cost="effort")
    assert job["summary"]["verified"]
    return job


def test_a_verified_studio_gait_has_its_style_fit_an_unverified_one_none(server, solved):
    gait = server.get(f"/api/gaits/{solved['gait_id']}")[1]
    stored = server.server.studio.stored(solved["gait_id"])
    fit = rules.fit(gait_features(stored.gait, stored.robot))  # computed here, directly
    assert gait["styles"]["scores"] == pytest.approx({k: v.score for k, v in fit.scores.items()})
    assert (gait["styles"]["verdict"], gait["styles"]["margin"]) == (
        fit.verdict,
        pytest.approx(fit.margin),
    )
    assert solved["summary"]["styles"]["verdict"] == fit.verdict
    unverified = dataclasses.replace(
        stored.gait, verification={**stored.gait.verification, "verified": False}
    )
    other = style_json(unverified, stored.robot)
    assert "scores" not in other and "only given to verified gaits" in other["note"]


@pytest.mark.slow  # builds the problem with the style terms
def test_a_style_request_solves_its_recipe_and_says_whether_it_got_its_label(server):
    job = server.solve(step_length=0.3, style="shuffle")
    assert job["request"]["style"] == "shuffle" and "style-lift" in job["request"]["cost"]
    gait = server.get(f"/api/gaits/{job['gait_id']}")[1]
    assert gait["source"]["style"] == "shuffle"
    assert gait["spec"]["cost"] == synthesis.style_cost("shuffle")
    status, reply = server.post("/api/solve", {"step_length": 0.3, "style": "amble"})
    assert status == 400 and "unknown style label 'amble'" in reply["error"]


def test_a_studio_gait_downloads_as_its_gait_file_and_a_csv(server, solved, tmp_path):
    job = solved
    payload = server.get(f"/api/gaits/{job['gait_id']}")[1]
    status, body, kind = server.call("GET", payload["urls"]["npz"])
    assert status == 200 and kind == "application/octet-stream"
    (tmp_path / "g.npz").write_bytes(body)
    gait = Gait.load(tmp_path / "g.npz")
    assert gait.spec.to_dict() == payload["spec"]
    assert np.array_equal(gait.q, np.array(payload["trajectories"]["q"]))
    status, body, kind = server.call("GET", payload["urls"]["csv"])
    assert status == 200 and kind.startswith("text/csv")
    table = pandas.read_csv(io.BytesIO(body))  # gaitopt export's table: "name [unit]" columns
    names = payload["robot"]["coordinates"]

    def columns(prefix: str) -> list[str]:
        return [c for c in table.columns if c.startswith(prefix)]

    for prefix in ("q_", "v_", "a_"):
        assert [c.split(" [")[0] for c in columns(prefix)] == [f"{prefix}{n}" for n in names]
    assert columns("u_") == ["u_hip_b [N m]"]
    points = table[table["grid"] == "collocation"]  # the gait's own arrays, exactly
    assert np.array_equal(points["t [s]"].to_numpy(), gait.times)
    assert np.array_equal(points[columns("q_")].to_numpy(), gait.q)
    assert np.array_equal(points[columns("v_")].to_numpy(), gait.v)
    assert np.array_equal(points["u_hip_b [N m]"].to_numpy(), gait.u[:, 0])


def test_a_studio_gait_is_added_to_a_library_with_its_descriptors(server, solved, library):
    job = solved
    path = library.parent / "kept.sqlite"
    body = {"gait": job["gait_id"], "path": str(path)}
    status, reply = server.post("/api/library/add", body)
    assert status == 404 and "ask to create it" in reply["error"] and not path.exists()
    status, reply = server.post("/api/library/add", {**body, "create": True})
    assert status == 200 and reply["added"] and reply["count"] == 1 and reply["verified"]
    stored = server.server.studio.stored(job["gait_id"])
    with Library(path) as lib:
        entry = lib.get(reply["id"])
        assert entry.verified and np.array_equal(entry.gait().q, stored.gait.q)
        # stored with the descriptors a sweep writes (the writer's derive)
        direct = gait_descriptors(stored.gait, stored.robot)
        assert entry.descriptors == pytest.approx(direct, nan_ok=True)
        # filed under the point asked for (TL 0.3 on the default mesh), as a sweep files it
        assert entry.spec.step_length == 0.3
    again = server.post("/api/library/add", body)[1]
    assert (again["added"], again["id"], again["count"]) == (False, reply["id"], 1)
    status, reply = server.post("/api/library/add", {**body, "path": "/etc/kept.sqlite"})
    assert status == 403 and "library directories" in reply["error"]
    status, reply = server.post("/api/library/add", {"gait": "g999", "path": str(path)})
    assert status == 404 and "no gait 'g999'" in reply["error"]


@browser
@pytest.mark.slow
def test_page_solves_a_style_shows_its_scores_and_keeps_the_gait(server, library):
    """Style choice → Solve: the result card shows the gait's own label and scores as the server
    computed them, the download links serve its files, and "Add to library" stores it."""
    driver = make_driver()
    try:
        open_studio(driver, server)
        driver.execute_script(
            "const s = document.querySelector('#tl'); s.value = '0.2';"
            "s.dispatchEvent(new Event('input', {bubbles: true}));"
        )
        driver.execute_script(
            "const s = document.querySelector('#style'); s.value = 'shuffle';"
            "s.dispatchEvent(new Event('change', {bubbles: true}));"
        )
        gait_id = solve_in_page(driver, None)
        gait = server.get(f"/api/gaits/{gait_id}")[1]
        assert gait["source"]["style"] == "shuffle" and gait["summary"]["step_length"] == 0.2
        verdict = driver.find_element("id", "style-verdict")
        assert verdict.get_attribute("data-verdict") == gait["styles"]["verdict"]
        assert verdict.text == gait["styles"]["describe"]
        asked = driver.find_element("id", "style-asked")
        assert asked.get_attribute("data-met") == str(gait["styles"]["label"] == "shuffle").lower()
        cell = driver.find_element("css selector", "td[data-key=style-shuffle]")
        assert float(cell.get_attribute("data-value")) == gait["styles"]["scores"]["shuffle"]
        for key in ("npz", "csv"):
            link = driver.find_element("id", f"download-{key}")
            assert link.get_attribute("href").endswith(gait["urls"][key])
        path = driver.find_element("id", "add-path")
        path.clear()
        path.send_keys(str(library.parent / "from-page.sqlite"))
        driver.find_element("id", "add-create").click()
        driver.find_element("id", "add-library").click()
        status = wait_for(
            lambda: (t := driver.find_element("id", "add-status").text).startswith("added") and t,
            what="the gait to be added",
        )
        with Library(library.parent / "from-page.sqlite") as lib:
            (entry,) = lib.query()
        assert f"gait #{entry.id}" in status and entry.spec.cost == gait["spec"]["cost"]
        assert not js_errors(driver)
    finally:
        quit_driver(driver)
