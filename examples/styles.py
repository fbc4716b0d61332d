"""Gaits made to a style, scored against the study's six labels, then a palette picked from them.

Each recipe is a cost mix of the study's effort and style terms (gaitopt.styles.synthesis); every
gait is verified like any other, and only verified gaits are ranked and picked.
"""

from gaitopt.library.store import Library
from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.solver import GaitSolver
from gaitopt.styles import palette, ranking, synthesis
from viz.palette import write_figure

solver = GaitSolver(synthesis.add_terms(GaitProblem("compass", "lgr", intervals=20)))
robot = solver.problem.robot
with Library("styles.sqlite", create=True) as library:
    for step_length, labels in ((0.3, ("shuffle", "skim", "drag")), (0.6, ("lope",))):
        base = solver.solve(step_length, "effort")
        library.add(base, robot)
        for name in labels:
            gait = solver.solve(step_length, synthesis.recipe(name), guess=base)
            library.add(gait, robot)
            scores = ranking.style_scores(gait, robot)
            print(
                f"TL {step_length} {name:<8} verified {gait.verified!s:<5} "
                f"{name} score {scores[name]:.2f} (effort gait: "
                f"{ranking.style_scores(base, robot)[name]:.2f})"
            )
    light = solver.solve(0.6, synthesis.style_cost(effort="light,sustained"), guess=base)
    print(
        "Effort light+sustained:",
        {k: round(v, 2) for k, v in ranking.style_scores(light, robot).items()},
    )

    for label, rows in ranking.rank(library, top=1).items():
        print(f"best {label:<8} gait {rows[0]['id']} ({rows[0]['score']:.2f}): {rows[0]['reason']}")
    chosen = palette.select(library, k=4)
    print("palette:", chosen.to_json()["gaits"], f"min distance {chosen.min_pairwise_distance:.2f}")
    write_figure(chosen, "palette.png")
