"""A 3D step of ODRI Bolt (quaternion base, 3D point contacts), checked, animated and drawn.

Run: python examples/walk_bolt.py [step_length] [step_width]
Writes bolt.html (offline meshcat animation with Bolt's STL meshes) and bolt_front.png.
"""

import sys

import gaitopt
import viz
from gaitopt.problem.formulation import GaitProblem
from gaitopt.results.metrics import lateral_sway
from gaitopt.solving.solver import GaitSolver

step_length = float(sys.argv[1]) if len(sys.argv) > 1 else 0.15
step_width = float(sys.argv[2]) if len(sys.argv) > 2 else 0.2

robot = gaitopt.load_robot("bolt")  # the URDF comes from example-robot-data
solver = GaitSolver(GaitProblem(robot, scheme="lgr", intervals=8))
gait = solver.solve(step_length, "effort", step_width=step_width)

ver = gait.verification
print(f"success {gait.success}, step time {gait.step_time:.3f} s, {gait.iterations} iterations")
print(
    f"verified position error {ver['max_position_error']:.1e}, impact valid {ver['impact_valid']}"
)
print(f"lateral sway {lateral_sway(gait, robot):.3f} m")
viz.export_html(gait, robot, "bolt.html", steps=4)
viz.snapshot_figure(gait, robot, path="bolt_front.png", projection="yz")
