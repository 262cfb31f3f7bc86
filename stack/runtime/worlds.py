"""The world catalogue as the server sees it: DESIGN.md has the server talk to the stack
through ``runtime`` and ``core`` only, so the names it needs from ``stack.world`` pass here
(the world-spec grammar included: the server parses with ``parse_spec(..., paths=False)``)."""

from stack.world.generators import GENERATORS
from stack.world.render import render
from stack.world.shipped import shipped_maps
from stack.world.spec import MAX_SEED, WorldSpec, load_world, parse_spec, world_entry
from stack.world.world import World, check_pose

__all__ = ["GENERATORS", "MAX_SEED", "World", "WorldSpec", "check_pose", "load_world", "parse_spec", "render",
           "shipped_maps", "world_entry"]
