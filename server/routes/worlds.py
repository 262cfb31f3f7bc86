"""Worlds for the operator console: what can be picked, its geometry, and a picture of it.

``GET /api/worlds`` lists the generator families and the shipped maps; ``GET /api/worlds/{spec}``
gives one world's grid geometry (resolution, origin, size in cells), its start pose and goal;
``GET /api/worlds/{spec}/preview.png`` is ``stack.world.render`` of it (route, start, goal,
scale bar). A spec is ``GENERATOR:SEED``, ``MAP`` or ``MAP@SEED``: the stack's world-spec grammar
(``stack.world.spec.parse_spec`` with ``paths=False``: names only, never paths), with its errors.
Built worlds are cached per app (a generator or a large map takes a while).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from pathlib import Path as FilePath
from typing import Annotated, Literal

from fastapi import APIRouter, Path, Request
from fastapi.responses import Response
from pydantic import BaseModel, Field

from stack.runtime.worlds import World, WorldSpec, parse_spec

router = APIRouter(tags=["worlds"])

WorldSpecParam = Annotated[str, Path(max_length=120, description="GENERATOR:SEED, MAP or MAP@SEED (GET /api/worlds)")]
CACHE_SIZE = 16
PREVIEW_MAX_PX = 1400  # the preview's longer side is at most this [px] (scale >= 1 pixel per cell)
_lock = threading.Lock()


class WorldsPublic(BaseModel):
    generators: list[str] = Field(description="generator families: ask for NAME:SEED")
    maps: list[str] = Field(description="shipped maps: ask for NAME or NAME@SEED (the seed picks start/goal)")


class WorldInfo(BaseModel):
    spec: str = Field(description="the world's label, as a trial names it")
    name: str = Field(description="the world's name")
    kind: Literal["generator", "map"] = Field(description="generated from a seed, or a map file")
    source: str = Field(description="where it comes from: the generator, or the map file's name")
    resolution: float = Field(description="[m/cell]")
    origin: list[float] = Field(description="pose of cell (0, 0)'s corner [x m, y m, yaw rad]")
    width: int = Field(description="[cells] along x")
    height: int = Field(description="[cells] along y")
    start: list[float] = Field(description="default start [x m, y m, yaw rad]")
    goal: list[float] = Field(description="default goal [x m, y m]")
    route_length_m: float = Field(description="length of the reference route start -> goal [m]")
    preview_scale: int = Field(description="pixels per cell of preview.png")


def _world(request: Request, text: str) -> tuple[World, WorldSpec]:
    spec = parse_spec(text, paths=False)
    key = str(spec)
    with _lock:
        cache: OrderedDict[str, World] = getattr(request.app.state, "world_cache", None) or OrderedDict()
        request.app.state.world_cache = cache
        if key in cache:
            cache.move_to_end(key)
            return cache[key], spec
    from stack.runtime.worlds import load_world

    world = load_world(spec)
    with _lock:
        cache[key] = world
        while len(cache) > CACHE_SIZE:
            cache.popitem(last=False)
    return world, spec


def _source(source: str) -> str:
    """A world's source without the server's absolute paths (a shipped map: relative to the package)."""
    if not source.startswith("/"):
        return source
    from server.registry import display_path

    path, at, seed = source.partition("@")
    return display_path(FilePath(path), None) + at + seed


def _scale(world: World) -> int:
    longest = max(world.grid.width, world.grid.height)
    return max(1, min(4, PREVIEW_MAX_PX // max(longest, 1)))


@router.get("/worlds", operation_id="listWorlds", summary="List worlds",
            description="The world generators (GENERATOR:SEED) and the shipped maps (NAME[@SEED]) a "
            "trial's world may name.")
def list_worlds() -> WorldsPublic:
    from stack.runtime.worlds import GENERATORS, shipped_maps

    return WorldsPublic(generators=list(GENERATORS), maps=list(shipped_maps()))


@router.get("/worlds/{spec}", responses={422: {"description": "not GENERATOR:SEED or a shipped map NAME[@SEED]"}},
            operation_id="getWorld", summary="Describe a world",
            description="A world's grid (resolution, origin, size), its default start and goal and the "
            "length of its route, as a trial on it would use them.")
def get_world(spec: WorldSpecParam, request: Request) -> WorldInfo:
    world, parsed = _world(request, spec)
    g, o = world.grid, world.grid.origin
    return WorldInfo(spec=parsed.label, name=world.name, kind=parsed.kind, source=_source(world.source),
                     resolution=g.resolution, origin=[o.x, o.y, o.yaw], width=g.width, height=g.height,
                     start=[world.start.x, world.start.y, world.start.yaw], goal=[world.goal.x, world.goal.y],
                     route_length_m=round(world.route_length_m, 3), preview_scale=_scale(world))


@router.get("/worlds/{spec}/preview.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}},
                       422: {"description": "not GENERATOR:SEED or a shipped map NAME[@SEED]"}},
            operation_id="getWorldPreview", summary="World preview (PNG)")
def world_preview(spec: WorldSpecParam, request: Request) -> Response:
    """The world drawn by ``stack.world.render``: top of the image = the map's +y edge."""
    import cv2

    from stack.runtime.worlds import render

    world, _ = _world(request, spec)
    img = render(world, _scale(world))
    ok, png = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError("PNG encoding of a world preview failed")
    return Response(png.tobytes(), media_type="image/png", headers={"Cache-Control": "max-age=3600"})
