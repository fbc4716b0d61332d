"""A viewer rating study from start to finish: solve three gaits, make the study, take it, analyse.

The participants here are simulated over the study server's HTTP API (the same requests the
jsPsych pages send), so the example runs unattended; with people, run
``gaitopt study serve viewer_study`` and send them its URL instead.
"""

import json
import urllib.request

import numpy as np

import gaitopt
from gaitopt.library.store import Library
from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving.solver import GaitSolver
from gaitopt.study import (
    StudyGait,
    analyze_ratings,
    bar_chart,
    create_study,
    load_responses,
    make_server,
)
from gaitopt.study.analyze import report

robot = gaitopt.load_robot("compass")
solver = GaitSolver(GaitProblem(robot, scheme="lgr"))
with Library("viewer_study.sqlite", create=True) as library:
    ids = [
        library.add(solver.solve(0.25, "effort"), robot),  # short, slow steps
        library.add(solver.solve(0.7, "effort"), robot),  # long strides
        library.add(solver.solve(0.45, "swing-velocity"), robot),
    ]
labels = ["shuffle", "lope", "skim"]
study = create_study(
    "viewer_study.sqlite",
    [StudyGait(i, name) for i, name in zip(ids, labels, strict=True)],
    "viewer_study",
    video=False,  # the 3D animations only; drop this for MP4/GIF renders and the survey export
)

server = make_server(study)
server.quiet = True
server.start()


def post(path, body):
    request = urllib.request.Request(
        server.url + path, json.dumps(body).encode(), {"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(request) as response:
        return json.load(response)


config = server.study.config
rng = np.random.default_rng(7)
centre = {"shuffle": 5.5, "lope": 5.0, "skim": 3.5}  # what these simulated viewers think
for person in range(12):
    state = post("api/participants", {})
    pid = state["participant"]
    post("api/answers", {"participant": pid, "kind": "consent", "item": "consent", "value": True})
    quiz = {f"quiz{i + 1}": q["answer"] for i, q in enumerate(config["quiz"])}
    post("api/answers", {"participant": pid, "kind": "quiz", "item": "1", "value": quiz})
    for key in state["order"]:
        label = next(g["label"] for g in config["gaits"] if g["key"] == key)
        rating = int(np.clip(np.rint(rng.normal(centre[label], 1.2)), 1, 7))
        value = {"rating": rating, "explanation": f"viewer {person}: it does look like {label}"}
        post("api/answers", {"participant": pid, "kind": "rating", "item": key, "value": value})
    for check in server.study.checks.values():
        answer = check["answer"] if person != 3 else check["options"][0]  # one careless viewer
        post(
            "api/answers",
            {"participant": pid, "kind": "check", "item": check["id"], "value": answer},
        )
    print(
        f"participant {pid}: completion code {post('api/complete', {'participant': pid})['completion_code']}"
    )
server.close()

analysis = analyze_ratings(*load_responses(study))
print(report(analysis).split("\n\n")[0])
bar_chart(analysis, "viewer_study.png")
print(json.dumps(analysis.to_json())[:200], "...")
