"""Gaits made to a style, each checked for its label, then one gait per label picked from them.

Each recipe is a cost mix of the study's costs and style terms (gaitopt.styles.synthesis); every
gait is verified like any other, and only verified gaits are scored, ranked and picked. A gait has
a label only if that label is its best by a margin (gaitopt.styles.rules.fit).
"""

from gaitopt.library.store import Library
from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.solver import GaitSolver
from gaitopt.styles import assign, palette, ranking, synthesis
from gaitopt.styles.descriptors import gait_descriptors
from viz.palette import write_figure

solver = GaitSolver(synthesis.add_terms(GaitProblem("compass", "lgr", intervals=20)))
robot = solver.problem.robot
with Library("styles.sqlite", create=True, derive=gait_descriptors) as library:
    for step_length, labels in ((0.3, ("shuffle", "skim", "drag")), (0.6, ("lope",))):
        base = solver.solve(step_length, "effort")
        library.add(base, robot)
        for name in labels:
            gait = solver.solve(step_length, synthesis.recipe(name))
            library.add(gait, robot)
            fit = ranking.gait_fit(gait, robot)  # verified gaits only
            print(
                f"TL {step_length} --style {name:<8} verified {gait.verified!s:<5} "
                f"{'met' if fit.label == name else 'MISSED'}: {fit.describe()}"
            )
    light = solver.solve(0.6, synthesis.style_cost(effort="light,sustained"), guess=base)
    print("Effort light+sustained:", ranking.gait_fit(light, robot).describe())

    for label, rows in ranking.rank(library, top=1).items():
        r = rows[0]
        print(f"best {label:<8} gait {r['id']} ({r['score']:.2f}, margin {r['margin']:.2f})")
    chosen = assign.assign(library, ["drag", "lope", "shuffle", "skim", "saunter"])
    for g in chosen.to_json()["gaits"]:
        print(f"{g['label']:<8} gait {g['id']}: score {g['score']:.2f}, margin {g['margin']:.2f}")
    for missing in chosen.to_json()["missing"]:  # saunter: no gait here has it as its own
        print(f"missing {missing['label']}: {missing['reason']}")
    write_figure(palette.select(library, k=4), "palette.png")
