"""Solve the study's compass gait, check it, save it and draw it.

Run: python examples/solve_compass.py [step_length] [cost]
"""

import sys

import gaitopt
import viz
from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.solver import GaitSolver

step_length = float(sys.argv[1]) if len(sys.argv) > 1 else 0.5
cost = sys.argv[2] if len(sys.argv) > 2 else "effort"

robot = gaitopt.load_robot("compass")
solver = GaitSolver(GaitProblem(robot, scheme="lgr"))
gait = solver.solve(step_length, cost)

print(f"success {gait.success}, cost {gait.cost:.4f}, step time {gait.step_time:.3f} s")
print(f"verified state error {gait.verification['max_state_error']:.2e}")
print(f"impact valid: {gait.verification['impact_valid']}")
gait.save("compass.gait.npz")
viz.snapshot_figure(gait, robot, path="compass_snapshots.png")
viz.result_plots(gait, robot, path="compass_results.png")
