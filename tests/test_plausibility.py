"""Plausibility facts against gaits built with a known tilt, swing-foot peak, slip and bounds.

Compass geometry in closed form (as in ``synthetic_gaits``): a leg at angle θ from the vertical
puts its foot at hip − r (sin θ, cos θ). The tilt case rotates a free-flyer base by a known
rotation (yaw, then roll), whose tilt from upright is the roll angle whatever the yaw."""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from gaitopt.model.robot import load_robot
from gaitopt.results.gait import Gait
from gaitopt.results.plausibility import STATE_MARGIN, plausibility

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_gaits import STEP_TIME, THETA_MAX, compass_gait, tilted_gait  # noqa: E402

R = 1.0
BETA = 0.4  # how far the swing leg is lifted beyond the mirror of the stance leg (rad)
SLIP = 0.004  # how far the stance foot slides over the step (m)


@pytest.fixture(scope="module")
def compass():
    return load_robot("compass")


def _compass(points: int = 61, slip: float = 0.0) -> Gait:
    """Stance leg θa = −θm cos(πt/T); swing leg θb = −θa + β sin(πt/T) (lifted mid-step); the
    hip where the stance foot puts it, plus a slide s(t) = slip (1 − cos(πt/T)) / 2 in x."""
    t = np.linspace(0.0, STEP_TIME, points)
    w = np.pi / STEP_TIME
    th, dth = -THETA_MAX * np.cos(w * t), THETA_MAX * w * np.sin(w * t)
    thb, dthb = -th + BETA * np.sin(w * t), -dth + BETA * w * np.cos(w * t)
    s, ds = slip * (1 - np.cos(w * t)) / 2, slip * w * np.sin(w * t) / 2
    q = np.column_stack([R * np.sin(th) + s, R * np.cos(th), th, thb])
    v = np.column_stack([R * np.cos(th) * dth + ds, -R * np.sin(th) * dth, dth, dthb])
    return dataclasses.replace(compass_gait(points), times=t, q=q, v=v)


def _peak_closed_form() -> float:
    """max over t of the swing foot's height, r cos θa − r cos θb, on a fine grid (no model)."""
    t = np.linspace(0.0, STEP_TIME, 200001)
    th = -THETA_MAX * np.cos(np.pi * t / STEP_TIME)
    thb = -th + BETA * np.sin(np.pi * t / STEP_TIME)
    return float(np.max(R * np.cos(th) - R * np.cos(thb)))


def test_swing_foot_peak_and_a_pinned_stance_foot(compass):
    facts = plausibility(_compass(), compass)
    # sampled ~400 times a step, a peak between samples is missed by at most z'' dt² / 8 ~ 3e-6
    assert facts["swing_peak_height"] == pytest.approx(_peak_closed_form(), abs=5e-6)
    fine = plausibility(_compass(), compass, samples=6000)  # then only the Hermite error is left
    assert fine["swing_peak_height"] == pytest.approx(_peak_closed_form(), abs=1e-7)
    assert facts["swing_peak_height"] > 0.05  # the lift is real, not a rounding error
    assert facts["stance_slip"] < 1e-6  # pinned at the points; the interpolation errs by O(h⁴)
    assert facts["leg_length"] == pytest.approx(R)
    assert facts["max_tilt_deg"] is None  # a translating base cannot tilt


def test_a_sliding_stance_foot_is_its_slip(compass):
    facts = plausibility(_compass(slip=SLIP), compass)
    assert facts["stance_slip"] == pytest.approx(SLIP, rel=1e-9)  # the slide ends at t = T
    assert facts["swing_peak_height"] == pytest.approx(_peak_closed_form(), abs=5e-6)


def test_bounds_the_gait_sits_on(compass):
    gait = _compass()
    assert plausibility(gait, compass)["active_bounds"] == []
    u = gait.u.copy()
    u[[10, 11, 12], 0] = [50.0, -50.0, 49.99]  # 49.99 is within 1e-3 of the limit
    held = dataclasses.replace(
        gait.spec, step_time=(0.2, STEP_TIME), position_bounds={"hip_a": (-THETA_MAX, 1.0)}
    )
    active = plausibility(dataclasses.replace(gait, u=u, spec=held), compass)["active_bounds"]
    near = int(np.sum(gait.coordinate("hip_a") <= -THETA_MAX + STATE_MARGIN))
    assert near >= 1
    assert active == [
        f"step time at its upper bound {STEP_TIME:g} s",
        "hip_b torque at its limit 50 N m (3/61 points)",
        f"hip_a position at its lower bound {-THETA_MAX:g} ({near}/61 points)",
    ]


@pytest.mark.parametrize("yaw_rate", [0.0, 1.5])
def test_the_base_tilt_is_its_angle_from_upright_whatever_its_heading(yaw_rate):
    robot = load_robot("core_biped")
    roll = math.radians(30.0)
    facts = plausibility(tilted_gait(robot, roll, yaw_rate), robot)
    # at t = T/2 (a point) the roll is 30°; between points the geodesic stays within a hair of it
    assert facts["max_tilt_deg"] == pytest.approx(30.0, abs=0.05)
    upright = plausibility(tilted_gait(robot, 0.0, yaw_rate), robot)
    assert upright["max_tilt_deg"] == pytest.approx(0.0, abs=1e-6)  # yaw alone is no tilt


def test_a_solved_gait_reports_its_plausibility_in_the_summary_and_json(capsys):
    from gaitopt.cli import main

    assert main(["solve", "--step-length", "0.4", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["verified"] is True
    assert summary["max_tilt_deg"] is None and summary["active_bounds"] == []
    assert summary["stance_slip"] < 1e-3 and 0.0 < summary["swing_peak_height"] < 1.0
    assert summary["refinement_stopped"] == "verified"
    assert summary["wall_seconds"] >= summary["total_solve_seconds"] > 0
    assert main(["solve", "--step-length", "0.4"]) == 0
    text = capsys.readouterr().out
    assert "plausibility      swing foot peak" in text and "no bound active" in text


def test_a_base_on_its_posture_bounds_names_them():
    """A base rolled 30° at mid-step, turned by a known yaw: with the posture bounds put at
    those angles both are named, with the samples near them; with wider bounds neither is."""
    robot = load_robot("core_biped")
    yaw_rate = 1.0
    gait = tilted_gait(robot, math.radians(30.0), yaw_rate)
    yaw = math.degrees(yaw_rate * STEP_TIME)  # the heading at the last point

    def active(tilt: float, yaw_bound: float) -> list[str]:
        spec = dataclasses.replace(gait.spec, posture={"tilt": tilt, "yaw": yaw_bound})
        found = plausibility(dataclasses.replace(gait, spec=spec), robot)["active_bounds"]
        return [b for b in found if b.startswith("base")]

    on = active(30.0, yaw)
    assert [b.split(" (")[0] for b in on] == [
        "base tilt at its bound 30 deg",
        f"base yaw at its bound {yaw:.3g} deg",
    ]
    assert all(int(b.split("(")[1].split("/")[0]) >= 1 for b in on)
    assert active(31.0, yaw + 1.0) == []
