"""One verified gait per label on a library (by default the study grid's): prints the result.

For each of the six labels, ``gaitopt palette --labels`` (:func:`gaitopt.styles.assign.assign`)
picks a distinct verified gait; this prints its label score and margin, and then reads the
study's stated reason for the label *directly from the gait's trajectory* — Pinocchio forward
kinematics on the stored collocation points, none of gaitopt's descriptors — and checks it
(:func:`reason_failures`): slow or quick from the step time against the pendulum time
T_p = 2 sqrt(ℓ/g), lift from the swing foot's peak height, stride from TL, passing the landing
point and coming back from the swing foot's x, several swings from its direction reversals.
It also counts the library's gaits per own label (ties and gaits no label fits included).

Make the study grid's library once (keep it outside the repository), then run::

    gaitopt sweep --library ~/gaits/study.sqlite
    python bench/bench_palette.py ~/gaits/study.sqlite

``tests/test_styles_study_grid.py`` runs the same checks on a five-point library of the grid.
"""

from __future__ import annotations

import argparse
import collections
import time

import numpy as np

LABELS = ("drag", "lope", "saunter", "shuffle", "skim", "stagger")
#: A change of direction of the swing foot counts once it has gone back this many leg lengths.
BACK = 0.05


def facts(gait, robot) -> dict[str, float]:
    """What a viewer sees of a gait, from its trajectory by forward kinematics alone."""
    import pinocchio as pin

    model, data, d = robot.model, robot.model.createData(), robot.description
    frames = [model.getFrameId(name) for name in (d.hip_frame, d.feet[0], d.feet[1])]
    pos = []
    for q in np.asarray(gait.q):
        pin.framesForwardKinematics(model, data, q)
        pos.append([data.oMf[f].translation.copy() for f in frames])
    hip, stance, swing = np.moveaxis(np.array(pos), 1, 0)
    ell = float(np.linalg.norm(hip[0] - stance[0]))  # a straight stance leg at lift-off
    g = float(np.linalg.norm(model.gravity.linear))
    x = swing[:, 0] - stance[0, 0]
    return {
        "leg": ell,
        "T_over_Tp": float(gait.times[-1] - gait.times[0]) / (2 * np.sqrt(ell / g)),
        "TL_over_leg": gait.spec.step_length / ell,
        "peak_over_leg": float(swing[:, 2].max() - stance[0, 2]) / ell,
        "passes_over_leg": float(x.max() - x[-1]) / ell,
        "reversals": reversals(x, BACK * ell),
    }


def reversals(x: np.ndarray, back: float) -> int:
    """Changes of direction of ``x``, each counted once ``x`` has gone back by ``back``."""
    count, direction = 0, 0
    high = low = float(x[0])
    for value in map(float, x[1:]):
        high, low = max(high, value), min(low, value)
        if direction == 0 and max(value - low, high - value) >= back:
            direction = 1 if value - low >= back else -1
        elif direction == 1 and high - value >= back:
            count, direction, low = count + 1, -1, value
        elif direction == -1 and value - low >= back:
            count, direction, high = count + 1, 1, value
        high = value if direction == -1 else high
        low = value if direction == 1 else low
    return count


def reason_failures(label: str, f: dict[str, float], others: list[dict]) -> list[str]:
    """What of the study's reason for ``label`` the gait's facts ``f`` lack (empty: all met);
    ``others`` are the facts of the other labels' gaits (lope's stride is the longest)."""
    slow, quick = f["T_over_Tp"] >= 2.0, f["T_over_Tp"] <= 1.0
    low = f["peak_over_leg"] <= 0.1
    checks = {
        "drag": [("slow", slow), ("minimal lift", low), ("one swing", f["reversals"] <= 1)],
        "lope": [
            ("a long stride", f["TL_over_leg"] >= 0.6),
            ("the longest stride", all(f["TL_over_leg"] >= o["TL_over_leg"] for o in others)),
            ("not slow", not slow),
        ],
        "saunter": [
            ("leisurely", f["T_over_Tp"] >= 1.5),
            ("passes the landing point and comes back", f["passes_over_leg"] >= 0.05),
        ],
        "shuffle": [
            ("small steps", f["TL_over_leg"] <= 0.3),
            ("minimal lift", low),
            ("not slow", not slow),
        ],
        "skim": [("quick", quick), ("low but clear", 0.03 < f["peak_over_leg"] <= 0.2)],
        "stagger": [("slow", slow), ("several swings", f["reversals"] >= 3)],
    }[label]
    return [words for words, met in checks if not met]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("library", help="the study grid's library (see the docstring)")
    args = parser.parse_args()

    from gaitopt.library.store import Library
    from gaitopt.styles import rules
    from gaitopt.styles.assign import assign
    from gaitopt.styles.ranking import entry_robot, features, verified_entries

    with Library(args.library) as library:
        t0 = time.perf_counter()
        palette = assign(library, list(LABELS))
        seconds = time.perf_counter() - t0
        entries = verified_entries(library)
        robots: dict = {}
        verdicts = collections.Counter(rules.fit(features(e, robots)).verdict for e in entries)
        seen = {
            name: facts(e.gait(), entry_robot(e, robots))
            for name, e in zip(palette.names, palette.entries, strict=True)
        }
    print(f"{args.library}: {len(entries)} verified gaits; palette --labels in {seconds:.1f} s")
    print("own labels: " + ", ".join(f"{k} {v}" for k, v in sorted(verdicts.items())))
    for i, (name, entry) in enumerate(zip(palette.names, palette.entries, strict=True)):
        g, f = palette.gait_json(i), seen[name]
        lacking = reason_failures(name, f, [o for n, o in seen.items() if n != name])
        print(
            f"{name:<8} gait {entry.id:<4} TL {entry.spec.step_length:.2f} "
            f"{entry.spec.cost_name:<15} score {g['score']:.2f} margin {g['margin']:.2f} | "
            f"T/Tp {f['T_over_Tp']:.2f} peak {f['peak_over_leg']:.3f} l "
            f"passes {f['passes_over_leg']:.3f} l reversals {f['reversals']} | "
            + ("reason met" if not lacking else "LACKS " + ", ".join(lacking))
        )
    for name, why in palette.missing.items():
        print(f"{name:<8} MISSING: {why}")
    print(f"min pairwise distance {palette.min_pairwise_distance:.3g}")


if __name__ == "__main__":
    main()
