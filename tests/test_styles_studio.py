"""The style map: its JSON endpoint, its PNG, and the studio's library tab in headless Chromium."""

from __future__ import annotations

import numpy as np
import pytest
from test_studio import (
    Client,
    browser,
    click_tab,
    js_errors,
    make_driver,
    open_studio,
    quit_driver,
    start_server,
    wait_for,
)

from gaitopt.library.store import Library
from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.solver import GaitSolver
from gaitopt.styles.palette import descriptor_matrix
from gaitopt.styles.ranking import features
from gaitopt.styles.stylemap import style_map, style_map_png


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
    for p in data["points"]:
        assert p["best"] == max(p["scores"], key=p["scores"].get)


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
