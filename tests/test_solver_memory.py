"""A process's IPOPT solvers stay under its memory budget (gaitopt.solving.memory): the least
recently used are released, never the one in use, and a released solver rebuilt gives the same
gait (the same iterations and cost, bit for bit)."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from gaitopt.problem.formulation import GaitProblem
from gaitopt.solving import memory
from gaitopt.solving.solver import GaitSolver


class Owner:
    def __init__(self, name: str, size: list[float], weight: float) -> None:
        self.name, self.size, self.weight, self.released = name, size, weight, 0

    def release(self) -> None:
        self.released += 1
        self.size[0] -= self.weight


@pytest.fixture(autouse=True)
def empty_registry():
    memory._HELD.clear()
    yield
    memory._HELD.clear()


def test_the_least_recently_used_are_released_until_under_budget():
    size = [0.0]
    owners = [Owner(n, size, 3.0) for n in "abcd"]
    for owner in owners[:3]:
        size[0] += owner.weight
        assert memory.built(owner, measure=lambda: size[0], budget=lambda: 10.0) == []
    memory.used(owners[0])  # a is the most recent now: b is the oldest
    size[0] += owners[3].weight  # 12 > 10
    released = memory.built(owners[3], measure=lambda: size[0], budget=lambda: 10.0)
    assert [o.name for o in released] == ["b"] and size[0] == 9.0
    big = Owner("e", size, 100.0)
    size[0] += big.weight  # only e itself could bring it under: all others go, e stays
    released = memory.built(big, measure=lambda: size[0], budget=lambda: 10.0)
    assert [o.name for o in released] == ["c", "a", "d"] and big.released == 0
    assert list(memory._HELD) == [id(big)]


def test_nothing_is_released_where_memory_cannot_be_measured():
    size = [50.0]
    a, b = Owner("a", size, 1.0), Owner("b", size, 1.0)
    memory.built(a, measure=lambda: None, budget=lambda: 1.0)
    assert memory.built(b, measure=lambda: None, budget=lambda: 1.0) == []
    assert memory.built(b, measure=lambda: size[0], budget=lambda: None) == []


def test_a_dropped_owner_leaves_the_registry():
    owner = Owner("a", [0.0], 1.0)
    memory.used(owner)
    del owner
    gc.collect()
    assert not memory._HELD


def test_a_released_solver_is_rebuilt_and_solves_the_same(monkeypatch):
    """A budget below any process's size: building the 20-interval solver releases the
    10-interval one's, which solves again from the same guess to the same gait."""
    monkeypatch.setenv("GAITOPT_SOLVER_MEMORY_GB", "1e-9")
    coarse = GaitSolver(GaitProblem("compass", intervals=10))
    first = coarse.solve(0.4, "effort", refine=False, verify=False)
    assert coarse._solvers
    fine = coarse.on_mesh(20)
    fine.solve(0.4, "effort", refine=False, verify=False)
    assert not coarse._solvers and fine._solvers  # the older released, the one in use kept
    again = coarse.solve(0.4, "effort", refine=False, verify=False)
    assert again.iterations == first.iterations and again.cost == first.cost
    np.testing.assert_array_equal(again.q, first.q)
