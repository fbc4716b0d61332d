"""Extend the gait problem: a cost of your own and a path constraint of your own.

Costs and constraints are functions of (t, x, u, lam) returning CasADi expressions; x = [q; v].
Here: keep the hip high (a "proud" walk) while limiting torque to 8 N m.
"""

import numpy as np

import gaitopt
from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.solver import GaitSolver

robot = gaitopt.load_robot("compass")
hip_height = robot.index("base_z")

problem = GaitProblem(robot)
problem.add_cost("low-hip", lambda t, x, u, lam: -x[hip_height])
problem.add_constraint("torque-8", lambda t, x, u, lam: u, -8.0, 8.0)
solver = GaitSolver(problem)

plain = solver.solve(0.4, "effort")
proud = solver.solve(0.4, {"effort": 1.0, "low-hip": 5.0}, guess=plain)
for name, g in (("effort", plain), ("effort + high hip", proud)):
    mean_hip = np.mean(g.q[:, hip_height])
    print(
        f"{name:<18} success {g.success}  mean hip height {mean_hip:.4f} m  "
        f"max |u| {np.max(np.abs(g.u)):.2f} N m"
    )
assert np.max(np.abs(proud.u)) <= 8.0 + 1e-6
