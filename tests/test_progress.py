"""Progress events of solves and refinement (gaitopt.solving.progress): each checked against the
record the gait keeps of its own refinement, and against IPOPT's own iteration count."""

from __future__ import annotations

import json
import threading

import pytest

from gaitopt.cli import main
from gaitopt.model.robot import load_robot
from gaitopt.problem.formulation import GaitProblem
from gaitopt.results.gait import Gait
from gaitopt.solving.progress import (
    IpoptIteration,
    RefinementRound,
    Solve,
    from_dict,
    listening,
    report,
    to_dict,
)
from gaitopt.solving.solver import GaitSolver


@pytest.fixture(scope="module")
def refined():
    """A compass gait (swing velocity², TL 0.3) whose refinement takes several rounds, smoothing
    switched on and relaxed among them, with every event it reported."""
    solver = GaitSolver(GaitProblem(load_robot("compass"), "lgr"))
    events = []
    with listening(events.append, iterations=True):
        gait = solver.solve(0.3, "swing-velocity")
    return gait, events


def test_a_refinement_reports_each_round_it_records(refined):
    gait, events = refined
    record = gait.verification["refinement"]
    rounds = [e for e in events if isinstance(e, RefinementRound)]
    assert gait.verified and record["rounds"] >= 3  # a case with something to report
    assert [e.round for e in rounds] == list(range(1, record["rounds"] + 1))
    assert any(e.smoothing for e in rounds)  # the smoothed and relaxed rounds are rounds too
    # every round solved here, so each has its entry in the mesh log (after the first solve's)
    logged = record["meshes"][1:]
    assert len(logged) == len(rounds)
    for event, entry in zip(rounds, logged, strict=True):
        assert (event.intervals, event.degree) == (entry["intervals"], entry["degree"])
        assert event.max_state_error == entry["max_state_error"]
        assert event.iterations == entry["iterations"] and event.smoothing == entry["smoothing"]
        assert event.verified == entry["verified"] and event.success


def test_every_solve_is_one_event_and_the_iterations_add_up(refined):
    """One Solve (the first) plus one RefinementRound per round: their IPOPT iterations sum to
    what the refinement record counts, and IPOPT's iteration callback fired once per iteration
    of each solve, plus once at its starting point."""
    gait, events = refined
    record = gait.verification["refinement"]
    solves = [e for e in events if isinstance(e, Solve | RefinementRound)]
    assert isinstance(solves[0], Solve) and len(solves) == 1 + record["rounds"]
    assert sum(e.iterations for e in solves) == record["iterations"]
    runs, current = [], []
    for event in events:
        if isinstance(event, IpoptIteration):
            current.append(event)
        else:
            runs.append(current)
            current = []
    assert [len(run) for run in runs] == [e.iterations + 1 for e in solves]
    for run, solve in zip(runs, solves, strict=True):
        assert [e.iteration for e in run] == list(range(len(run)))
        assert {(e.intervals, e.degree) for e in run} == {(solve.intervals, solve.degree)}
        assert run[-1].infeasibility < 1e-6  # converged: IPOPT's last iterate is feasible


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_a_listener_that_raises_stops_its_solve_and_the_error_surfaces(error):
    """What a callback raises CasADi would swallow (a warning, a stopped solve): it comes out of
    the solve instead, a KeyboardInterrupt (Ctrl-C arriving during a watched solve) too."""
    solver = GaitSolver(GaitProblem(load_robot("compass"), "lgr"))
    spec = solver.spec(0.5)
    heard = []

    def broken(event):
        heard.append(event)
        if len(heard) == 3:
            raise error("a listener's bug")

    with listening(broken, iterations=True), pytest.raises(error, match="listener's bug"):
        solver.solve_spec(spec, coarse=True)
    assert len(heard) == 3  # IPOPT stopped at once
    gait = solver.solve_spec(spec, coarse=True)  # and the solver is none the worse
    assert gait.success
    with pytest.raises(KeyboardInterrupt):  # a stop the callback did not ask for: interrupted
        solver._iterations.start([], [], [], [])
        solver._iterations.finish("User_Requested_Stop")


def test_solves_no_one_watches_have_no_iteration_callback():
    """Only a solve with a listener for IPOPT's iterations runs on a solver with CasADi's
    iteration callback (where a signal's handler would run): sweeps and commands keep the plain
    ones."""
    solver = GaitSolver(GaitProblem(load_robot("compass"), "lgr"))
    with listening(lambda event: None):  # rounds and solves only
        solver.solve_spec(solver.spec(0.5), coarse=True)
    assert solver._iterations is None and all(not it for _, it in solver._solvers)


def test_listeners_hear_their_own_thread_only():
    heard, other = [], []
    event = Solve(0.5, "effort", 10, 4, 12, 0.1, True, "Solve_Succeeded", 1e-4, True)

    def elsewhere():
        with listening(other.append):
            report(event)

    with listening(heard.append):
        thread = threading.Thread(target=elsewhere)
        thread.start()
        thread.join()
        assert heard == [] and other == [event]
        report(IpoptIteration(0, 1.0, 0.0, 10, 4))  # asked for no iterations: not heard
        report(event)
    report(event)  # after the block: no one listens
    assert heard == [event]
    assert from_dict(to_dict(event)) == event  # as events travel between processes


def test_solve_verbose_prints_the_first_solve_and_each_round(tmp_path, capsys):
    out = tmp_path / "verbose.npz"
    args = ["solve", "--intervals", "4", "--degree", "3", "--verbose", "--json", "--out", str(out)]
    assert main(args) == 0
    captured = capsys.readouterr()
    json.loads(captured.out)  # stdout stays one JSON object
    lines = captured.err.strip().splitlines()
    record = Gait.load(out).verification["refinement"]
    assert record["rounds"] >= 1
    assert lines[0].startswith("solve: 4 intervals of degree 3")
    assert [line.split(":")[0] for line in lines[1:]] == [
        f"round {k}" for k in range(1, record["rounds"] + 1)
    ]
    final = record["meshes"][-1]
    assert f"{final['intervals']} intervals of degree {final['degree']}" in lines[-1]
    assert lines[-1].endswith("verified")


@pytest.mark.parametrize(
    "argv, verbose",
    [
        (["solve"], False),
        (["--verbose", "solve"], True),  # before the command, as every command accepts it
        (["solve", "--verbose"], True),
        (["sweep", "--verbose"], True),
        (["--verbose", "sweep"], True),
    ],
)
def test_verbose_may_come_before_or_after_the_command(argv, verbose):
    """``solve`` and ``sweep`` have a --verbose of their own (progress lines); the top-level flag
    must reach them too, not be reset by the subcommand's default."""
    from gaitopt.cli.commands import build_parser

    assert build_parser().parse_args(argv).verbose is verbose
