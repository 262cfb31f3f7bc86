"""The prediction bench cases build and run what their names say."""

from __future__ import annotations

import numpy as np

from stack.core import UNKNOWN
from stack.runtime.tools.bench.prediction import CASES


def test_cases_are_registered_under_the_design_names() -> None:
    assert set(CASES) == {"predict_shipped", "predict_full", "predict_stage"}


def test_window_cases_predict_150_cell_windows() -> None:
    for name in ("predict_shipped", "predict_full"):
        out = CASES[name]()()
        assert isinstance(out, np.ndarray) and out.shape == (1, 150, 150)


def test_stage_case_returns_a_merged_planning_map() -> None:
    step = CASES["predict_stage"]()
    pred = step()
    assert pred.predicted_window is not None and pred.predicted_window.data.shape == (150, 150)
    assert np.count_nonzero(pred.planning_map.data != UNKNOWN) > 0
