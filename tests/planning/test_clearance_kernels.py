"""The compiled point and segment tests agree with the vectorised numpy ones, relaxed zone,
rotated field and off-field points included."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from stack.core import OCCUPIED, OccupancyGrid, Pose2D
from stack.core.config import ClearanceConfig
from stack.planning.clearance import ClearanceChecker, build_clearance

RES = 0.1


def _checker(seed: int, outside_free: bool, relaxed: bool, yaw: float) -> ClearanceChecker:
    rng = np.random.default_rng(seed)
    data = np.zeros((40, 60), dtype=np.int8)
    data[rng.random(data.shape) < 0.03] = OCCUPIED
    grid = OccupancyGrid(data, RES, Pose2D(-1.0, 0.5, yaw))
    c = ClearanceChecker(build_clearance(grid, ClearanceConfig()), 0.3, outside_free)
    return c.relaxed(np.array([1.5, 2.0]), 0.8, 0.1) if relaxed else c


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 5), outside_free=st.booleans(), relaxed=st.booleans(),
       yaw=st.sampled_from([0.0, 0.7]), pts=st.lists(st.tuples(st.floats(-3, 8), st.floats(-2, 7)),
                                                      min_size=1, max_size=20))
def test_point_kernels_match_numpy(seed: int, outside_free: bool, relaxed: bool, yaw: float,
                                   pts: list[tuple[float, float]]) -> None:
    c = _checker(seed, outside_free, relaxed, yaw)
    xy = np.asarray(pts)
    one = np.array([c.clearance_at(x, y) for x, y in pts])
    np.testing.assert_allclose(one, c.clearance_many(xy), rtol=0, atol=1e-12)
    valid = [c.is_valid(x, y) for x, y in pts]
    assert all(type(v) is bool for v in valid)  # OMPL's bindings need Python bools
    assert valid == list(c.valid_many(xy))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 5), relaxed=st.booleans(), a=st.tuples(st.floats(-1, 5), st.floats(0, 4)),
       b=st.tuples(st.floats(-1, 5), st.floats(0, 4)))
def test_trace_finds_what_dense_sampling_finds(seed: int, relaxed: bool, a: tuple[float, float],
                                               b: tuple[float, float]) -> None:
    c = _checker(seed, True, relaxed, 0.0)
    pa, pb = np.asarray(a), np.asarray(b)
    dense = pa + np.linspace(0.0, 1.0, 2001)[:, None] * (pb - pa)
    ok = c.valid_many(dense)
    last = c.trace(pa, pb)
    if last is None:
        # clear by sphere tracing: only sub-step slivers (shorter than half a cell) may be missed
        bad = np.flatnonzero(~ok)
        assert len(bad) * np.hypot(*(pb - pa)) / 2000 < c.step_m
        assert c.trace_xy(*a, *b)
    else:
        assert not ok.all()
        assert not c.trace_xy(*a, *b)
        if last >= 0:
            seg = (pb - pa) / max(np.hypot(*(pb - pa)), 1e-12)
            assert c.is_valid(*(pa + seg * last))  # the reported last sample is itself valid
        else:
            assert not c.is_valid(*a)
