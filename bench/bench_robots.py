"""Every robot walks: the study's four costs at three step lengths on every shipped robot and on a
new 3D biped from its URDF and robot.toml only (prints its figures; not a test).

For each robot (compass, five_link, bolt, core_biped, core_biped_passive, and
``bench/fixtures/knee_biped``: point feet, a hip roll, a hip pitch and a knee per leg, a 9 kg
pelvis, ROS transmissions without rotor inertia), each cost (swing-angle, swing-velocity,
constant, effort) and each step length (0.1, 0.2, 0.3 m; 3D robots at a hip-width step, the
distance between their hip joints), one ``GaitSolver.solve`` from the default guess, refined until
verified at the default tolerance (state error 1e-3). Each gait is then measured with numeric
Pinocchio on a dense resampling of its motion (its own plausibility report,
:mod:`gaitopt.results.plausibility`):

- ``tilt``: the base's largest angle from upright (degrees; 3D robots), target <= 20;
- ``peak``: the swing foot's highest point (m), target <= a third of the leg length;
- ``slip``: how far the stance foot moves from where it stands (mm), target <= 1.

A row passes when the gait is verified and meets all three; for 3D robots the solve's wall time
(problems built per robot, solves, refinement, verification) has targets of median <= 20 s and
max <= 120 s. Run timed measurements under ``flock /tmp/gaitopt-bench.lock``.

Run: python bench/bench_robots.py [--robots NAME ...] [--costs NAME ...] [--step-lengths 0.1,0.2]
     [--swing-height M] [--json FILE]

The compass has no swing-foot ceiling by default (the study's problem: its swing-angle optimum
raises the foot 0.999 m), so its swing-angle rows miss the peak target unless
``--robots compass --swing-height 0.33`` gives it one.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import pinocchio as pin

import gaitopt
from gaitopt.model.robot import leg_length, leg_root
from gaitopt.problem.formulation import GaitProblem
from gaitopt.results.plausibility import plausibility as gait_plausibility
from gaitopt.solving.solver import GaitSolver

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "knee_biped" / "robot.toml"
ROBOTS = ("compass", "five_link", "bolt", "core_biped", "core_biped_passive", str(FIXTURE))
COSTS = ("swing-angle", "swing-velocity", "constant", "effort")
STEP_LENGTHS = (0.1, 0.2, 0.3)
TILT, SLIP = 20.0, 1e-3  # degrees, m
SECONDS_MEDIAN, SECONDS_MAX = 20.0, 120.0


def hip_width(robot) -> float:
    """The lateral distance between the legs' first joints (0 for planar robots)."""
    if "base_y" not in robot.coordinate_names:
        return 0.0
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    hips = [data.oMi[leg_root(robot, foot)].translation[1] for foot in robot.description.feet]
    return float(abs(hips[0] - hips[1]))


def plausibility(gait, robot) -> dict[str, float]:
    """Largest base tilt (deg), swing-foot peak (m) and stance-foot slip (m): the gait's own
    plausibility report (:mod:`gaitopt.results.plausibility`, numeric Pinocchio on a dense
    resampling), which every verification stores; measured anew for a gait without it."""
    found = gait.verification.get("plausibility") or gait_plausibility(gait, robot)
    return {
        "tilt": found["max_tilt_deg"] or 0.0,  # None: a base that cannot rotate
        "peak": found["swing_peak_height"],
        "slip": found["stance_slip"],
        "active_bounds": found["active_bounds"],
    }


def measure(robot_name: str, costs, step_lengths, swing_height: float | None = None) -> list[dict]:
    """One row per (cost, step length) of one robot; ``swing_height`` (m) overrides its
    swing-foot ceiling (the compass has none by default: the study's problem)."""
    robot = gaitopt.load_robot(robot_name)
    posture = None if swing_height is None else {"swing_height": swing_height}
    solver = GaitSolver(GaitProblem(robot, "lgr", swing_ceiling=True if posture else None))
    width, ell = hip_width(robot), leg_length(robot)
    rows = []
    for cost in costs:
        for step in step_lengths:
            start = time.perf_counter()
            gait = solver.solve(step, cost, step_width=width, posture=posture)
            seconds = time.perf_counter() - start
            found = plausibility(gait, robot)
            plausible = (
                found["tilt"] <= TILT + 1e-6 and found["peak"] <= ell / 3 and found["slip"] <= SLIP
            )
            rows.append(
                {
                    "robot": robot.name,
                    "3d": width > 0,
                    "cost_name": cost,
                    "step_length": step,
                    "step_width": width,
                    "verified": bool(gait.verified),
                    "plausible": bool(plausible),
                    "cost": float(gait.cost),
                    "step_time": gait.step_time,
                    **found,
                    "peak_bound": ell / 3,
                    "seconds": seconds,
                    "intervals": gait.spec.intervals,
                    "iterations": gait.summary()["total_iterations"],  # what load does not change
                    "regularization": gait.solver_stats.get("regularization"),
                    "reasons": gait.verification.get("verified_reasons"),
                }
            )
            print(_line(rows[-1]), flush=True)
    return rows


def _line(r: dict) -> str:
    ok = "pass" if r["verified"] and r["plausible"] else "FAIL"
    return (
        f"{r['robot']:<19}{r['cost_name']:<15}{r['step_length']:>4.2f}  {ok:<5}"
        f"{'yes' if r['verified'] else 'no':<9}{r['cost']:>11.4g}{r['step_time']:>8.3f}"
        f"{r['tilt']:>7.1f}{r['peak']:>8.3f}/{r['peak_bound']:<6.3f}{1e3 * r['slip']:>8.3f}"
        f"{r['seconds']:>9.1f}{r['intervals']:>5}{r['iterations']:>6}"
        + "".join(f"  {b}" for b in r["active_bounds"] if b.startswith("step time"))
        + ("" if r["verified"] else f"  {'; '.join(r['reasons'] or [])}")
    )


HEADER = (
    f"{'robot':<19}{'cost':<15}{'TL':>4}  {'row':<5}{'verified':<9}{'cost':>11}{'T s':>8}"
    f"{'tilt°':>7}{'peak/bound m':>15}{'slip mm':>8}{'seconds':>9}{'N':>5}{'iter':>6}"
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS))
    parser.add_argument("--costs", nargs="+", default=list(COSTS), choices=COSTS)
    parser.add_argument("--step-lengths", default=",".join(map(str, STEP_LENGTHS)))
    parser.add_argument("--json", type=Path, help="write the rows as JSON")
    parser.add_argument(
        "--swing-height", type=float, help="swing-foot ceiling (m) for every robot solved"
    )
    args = parser.parse_args()
    steps = tuple(float(s) for s in args.step_lengths.split(","))
    print(HEADER, flush=True)
    rows = []
    for name in args.robots:  # the JSON grows robot by robot: a long run keeps what it measured
        rows += measure(name, args.costs, steps, args.swing_height)
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))
    passed = sum(r["verified"] and r["plausible"] for r in rows)
    print(f"{passed}/{len(rows)} rows verified at the default tolerance and plausible")
    solid = [r["seconds"] for r in rows if r["3d"]]
    if solid:
        median, worst = statistics.median(solid), max(solid)
        print(
            f"3D solves from the default guess: median {median:.1f} s (target <= "
            f"{SECONDS_MEDIAN:g}), max {worst:.1f} s (target <= {SECONDS_MAX:g}), {len(solid)} solves"
        )


if __name__ == "__main__":
    main()
