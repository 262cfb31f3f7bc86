"""Bench cases of the perception stage (paper Sec. IV-A) on a generated office world.

depth_render: one 160 x 90 D435 frame (ray march, ghosts, noise); depth_filter: the Sobel 5 x 5
gradient filter on one frame; map_update: integrate one filtered frame into a global map that
already holds the first half of the drive, then publish it. Each call cycles through frames
taken along the world's route.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from stack.core import DepthFrame, Pose2D
    from stack.world.world import World

_WORLD = ("office", 1)
_POSES = 40


def _along_route() -> tuple[World, list[Pose2D]]:
    from stack.runtime.tools.scripted_drive import pose_along, route_length
    from stack.world.generators import generate

    world = generate(*_WORLD)
    length = route_length(world.route)
    poses = [pose_along(world.route, s) for s in np.linspace(0.0, length, _POSES)]
    return world, poses


def _depth_render() -> Callable[[], object]:
    from stack.sim.depth_camera import DepthCamera

    world, poses = _along_route()
    camera = DepthCamera(world.grid)
    rng = np.random.default_rng(0)
    cycle = itertools.cycle(poses)
    return lambda: camera.render(next(cycle), 0.0, rng)


def _frames() -> tuple[World, list[DepthFrame]]:
    from stack.sim.depth_camera import DepthCamera

    world, poses = _along_route()
    camera = DepthCamera(world.grid)
    rng = np.random.default_rng(0)
    return world, [camera.render(p, i / 15.0, rng) for i, p in enumerate(poses)]


def _depth_filter() -> Callable[[], object]:
    from stack.perception.depth_filter import filter_depth

    _, frames = _frames()
    cycle = itertools.cycle(frames)
    return lambda: filter_depth(next(cycle))


def _map_update() -> Callable[[], object]:
    from stack.perception.depth_filter import filter_depth
    from stack.perception.mapper import OccupancyMapper

    world, frames = _frames()
    grid = world.grid
    w, h = grid.extent_m
    mapper = OccupancyMapper(bounds_xy=(grid.origin.x, grid.origin.y, grid.origin.x + w, grid.origin.y + h))
    filtered = [filter_depth(f) for f in frames]
    for f in filtered[: len(filtered) // 2]:
        mapper.integrate(f)
    cycle = itertools.cycle(filtered[len(filtered) // 2:])

    def update() -> object:
        frame = next(cycle)
        mapper.integrate(frame)
        return mapper.publish(frame.stamp_s)

    return update


CASES: dict[str, Callable[[], Callable[[], object]]] = {
    "depth_render": _depth_render,
    "depth_filter": _depth_filter,
    "map_update": _map_update,
}
