"""What a trial on the real car is: its spec, its controls and its result (run by hardware_trial.py).

A hardware trial is a goal in the mapper's fixed frame plus v_max / prediction / seed / timeout;
it runs in wall-clock time. Its outcome is set automatically as ``aborted``, ``error``,
``timeout`` or ``planner_failure``; otherwise (the goal reached by the mapper's odometry, or
ended by the operator) it is None: success or collision is the operator's call (docs/hardware.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from stack.core import ConfigError
from stack.runtime.loop import Controls
from stack.runtime.outcome import FailureReason, Outcome, TrialMetrics


class HardwareControls(Controls):
    """The Controls of a hardware trial; ``end`` finishes it for the operator to judge."""


@dataclass(frozen=True, slots=True)
class HardwareTrialSpec:
    """One trial on the car: a goal in the mapper's fixed frame and the trial's settings."""

    goal_xy: tuple[float, float]  # [m], in BridgeConfig.frame_id
    v_max: float = 3.0  # [m/s]
    prediction: str = "none"  # "none", "zero-shot" or a model id (no ground truth on the car)
    seed: int = 0  # planner randomness
    timeout_s: float = 60.0  # wall clock
    name: str = ""

    def __post_init__(self) -> None:
        if len(self.goal_xy) != 2 or not all(math.isfinite(g) for g in self.goal_xy):
            raise ConfigError(f"goal_xy must be two finite numbers, got {self.goal_xy!r}")
        if not 0 < self.v_max <= 20:
            raise ConfigError(f"v_max must be in (0, 20] m/s, got {self.v_max}")
        if not self.timeout_s > 0:
            raise ConfigError(f"timeout_s must be > 0, got {self.timeout_s}")
        if self.prediction in ("oracle", "known-map"):
            raise ConfigError(f"prediction {self.prediction!r} needs the ground truth, which the car lacks")


@dataclass(frozen=True, slots=True)
class HardwareTrialResult:
    """How a hardware trial ended. ``outcome`` None: for the operator to judge (success, collision)."""

    outcome: Outcome | None
    goal_reached: bool  # the mapper's odometry put the car within the goal tolerance
    metrics: TrialMetrics  # measured on the mapper's pose; min_clearance_m on the observed map
    model: str
    log_path: str | None
    message: str = ""
    reason: FailureReason | None = None  # None when it ended normally (the operator judges) or succeeded

    def summary(self) -> dict[str, object]:
        """The flat dict the server stores: the keys of TrialResult.summary() plus ``goal_reached``
        (``realtime_factor`` is 1 on the car and left out)."""
        m = self.metrics
        return {"outcome": self.outcome.value if self.outcome is not None else None,
                "goal_reached": self.goal_reached, "time_to_goal_s": m.time_to_goal_s,
                "path_length_m": round(m.path_length_m, 3), "max_speed_mps": round(m.max_speed_mps, 3),
                "mean_speed_mps": round(m.mean_speed_mps, 3), "min_clearance_m": round(m.min_clearance_m, 3),
                "duration_s": round(m.duration_s, 3), "replans": m.replans, "plan_failures": m.plan_failures,
                "recoveries": m.recoveries, "unknown_share": round(m.unknown_share, 4),
                "predicted_share": round(m.predicted_share, 4),
                "predicted_occupied_share": round(m.predicted_occupied_share, 4),
                "predicted_free_share": round(m.predicted_free_share, 4),
                "mean_tracking_error_m": round(m.mean_tracking_error_m, 3),
                "max_tracking_error_m": round(m.max_tracking_error_m, 3),
                "model": self.model, "log_path": self.log_path, "message": self.message,
                "reason": self.reason.value if self.reason is not None else None,
                "stage_latency_ms": {k: {"p50": round(v.p50_ms, 3), "p95": round(v.p95_ms, 3),
                                          "max": round(v.max_ms, 3)} for k, v in m.stage_latency.items()}}
