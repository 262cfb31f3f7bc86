"""The simulator's bench cases build and run, and each times what its name says."""

import pytest

from stack.runtime.tools.bench.sim import CASES


@pytest.mark.parametrize("name", sorted(CASES))
def test_case_runs(name: str) -> None:
    fn = CASES[name]()
    fn()
    fn()


def test_collision_case_is_the_slow_path_next_to_a_wall() -> None:
    from stack.runtime.tools.bench.sim import _checker_near_wall

    checker, pose = _checker_near_wall()
    off = checker.footprint.centre_offset_m
    assert checker.distance_at(pose.x + off, pose.y) <= checker.footprint.circumradius_m + 0.1
    assert not checker.collides(pose)
    assert checker.clearance_m(pose) == pytest.approx(0.03, abs=1e-6)
