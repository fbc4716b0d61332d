"""From a sweep to a forced-choice viewer study's analysis, end to end, on simulated viewers.

1. sweep step length and cost into a gait library (every kept gait verified by forward simulation);
2. give each of the six style labels its own verified gait, the one the label fits best by a
   margin (``gaitopt palette --labels``: :func:`gaitopt.styles.assign.assign`);
3. make a forced-choice study: each viewer sees every gait and picks the label that fits it best;
4. simulate viewers over the study server's HTTP API (the requests the jsPsych pages send):
   each picks the gait's own label with probability 0.6, else a label at random; one is careless
   in an attention check and one declines consent;
5. analyse: confusion matrix, accuracy against chance, kappa, recall per label.

With people instead: ``gaitopt study serve forced_choice_study`` and send them its URL.
"""

import json
import urllib.request

import numpy as np

from gaitopt.library.store import Library
from gaitopt.study import StudyGait, bar_chart, create_study, load_responses, make_server
from gaitopt.study.analyze import analyze_ratings, report
from gaitopt.styles.assign import assign
from gaitopt.sweeps.grid import STUDY_COSTS, Grid
from gaitopt.sweeps.pipeline import sweep

LABELS = ["drag", "lope", "saunter", "shuffle", "skim", "stagger"]

# 1. a small sweep: the study's four costs at TL 0.2 m and the constant cost at 0.7 m (5 points,
#    several branches each), enough for every label to have a gait of its own
for grid in (
    Grid(step_length=(0.2,), cost=STUDY_COSTS),
    Grid(step_length=(0.7,), cost=("constant",)),
):
    print(sweep(grid, "forced_choice.sqlite", executor="serial").to_dict())

# 2. one distinct verified gait per label
with Library("forced_choice.sqlite") as library:
    palette = assign(library, LABELS)
for entry, name, fit in zip(palette.entries, palette.names, palette.fits, strict=True):
    print(
        f"{name:<8} gait {entry.id:>3}  score {fit.scores[name].score:.2f}  {fit.scores[name].reason}"
    )
for name, why in palette.missing.items():
    print(f"{name:<8} no gait of its own: {why}")
labels = palette.names
if len(labels) < 2:
    raise SystemExit(f"only {labels} have a gait of their own: a forced choice needs two labels")

# 3. the study
study = create_study(
    "forced_choice.sqlite",
    [StudyGait(entry.id, name) for entry, name in zip(palette.entries, labels, strict=True)],
    "forced_choice_study",
    video=False,  # the 3D animations only; drop this for MP4/GIF renders and the survey export
    design="forced-choice",
)

# 4. simulated viewers, through the server's API
server = make_server(study)
server.quiet = True
server.start()


def post(path, body):
    request = urllib.request.Request(
        server.url + path, json.dumps(body).encode(), {"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(request) as response:
        return json.load(response)


def answer(pid, kind, item, value):
    post("api/answers", {"participant": pid, "kind": kind, "item": item, "value": value})


config = server.study.config
label_of = {g["key"]: g["label"] for g in config["gaits"]}
rng = np.random.default_rng(24)
for viewer in range(30):
    state = post("api/participants", {"external": {"PROLIFIC_PID": f"viewer-{viewer}"}})
    pid = state["participant"]
    answer(pid, "consent", "consent", viewer != 29)  # the last one declines
    if viewer == 29:
        continue
    answer(pid, "quiz", "1", {f"quiz{i + 1}": q["answer"] for i, q in enumerate(config["quiz"])})
    for key in state["order"]:
        right = rng.random() < 0.6
        choice = label_of[key] if right else state["label_order"][rng.integers(len(labels))]
        answer(pid, "rating", key, {"choice": choice, "explanation": f"viewer {viewer}"})
    for check in server.study.checks.values():
        answer(pid, "check", check["id"], check["answer"] if viewer != 3 else check["options"][0])
    answer(pid, "demographic", "age", str(20 + viewer))
    post("api/complete", {"participant": pid})
server.close()

# 5. the analysis
analysis = analyze_ratings(*load_responses(study))
print(report(analysis).split("\n\n")[0])
bar_chart(analysis, "forced_choice.png")
print("wrote forced_choice.png and forced_choice_study/participants.csv")
