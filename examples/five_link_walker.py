"""The same formulation on a knee'd five-link walker, with swing-foot clearance."""

import gaitopt
from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.solver import GaitSolver

walker = gaitopt.load_robot("five_link")
gait = GaitSolver(GaitProblem(walker)).solve(0.4, "effort")
print(gait.summary())
gait.save("five_link.gait.npz")
