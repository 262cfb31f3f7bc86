"""Following a recovery manoeuvre with ideal kinematics, for the recovery and manoeuvre tests."""

from __future__ import annotations

import math

from stack.control.recovery import Recovery
from stack.core import State


def follow(rec: Recovery, state: State, t: float, wheelbase_m: float, steps: int = 2000) -> list[State]:
    """The states at each 50 Hz command (speed and steering as commanded, 4 Euler substeps) until
    the manoeuvre ends or ``steps`` run out; the first is ``state``."""
    states = [state]
    for _ in range(steps):
        cmd = rec.command(state, t)
        if cmd is None:
            break
        v = 0.0 if cmd.brake else cmd.speed_mps
        x, y, th = state.x, state.y, state.theta
        for _ in range(4):
            x += v * math.cos(th) * 0.005
            y += v * math.sin(th) * 0.005
            th += v * math.tan(cmd.steering_rad) / wheelbase_m * 0.005
        state = State(x, y, v, th, cmd.steering_rad)
        states.append(state)
        t += 0.02
    return states
