"""Self-supervised dataset collection for map prediction (paper Sec. IV-A-4).

For each world the car drives its reference route at a low speed (scripted, no dynamics:
stack/runtime/tools/scripted_drive.py) while the depth camera, gradient filter and mapper run. At every
map publication (~3 Hz) the 120 x 120 observed window around the car is recorded. After the
drive, the 150 x 150 window around each recorded pose is cut from the car's own final map: the
"expanded ground truth map after the environment has been explored" of the paper, not the
simulator's truth, so the labels come from the robot's sensors alone. One shard per world.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stack.core.config import StackConfig
from stack.core.window import input_window, output_window
from stack.prediction.dataset import write_manifest, write_shard
from stack.runtime.tools.scripted_drive import drive_route
from stack.world.spec import load_world, parse_spec

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class CollectSummary:
    """What a collection wrote."""

    out_dir: Path
    samples: int
    worlds: int
    manifest: Path


def collect(worlds: Sequence[str], out_dir: Path, *, speed_mps: float = 1.0, seed: int = 0,
            config: StackConfig | None = None,
            progress: Callable[[str, int], None] | None = None) -> CollectSummary:
    """Drive every world spec in ``worlds`` and write shards and a manifest into ``out_dir``.

    ``seed`` seeds the sensor noise (world i uses seed + i); ``progress(world, n_samples)`` is
    called after each world.
    """
    cfg = config or StackConfig()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    specs = [s.strip() for s in worlds]
    for s in specs:
        parse_spec(s)  # fail on a bad spec before driving anything
    shards: list[dict[str, Any]] = []
    samples: list[dict[str, Any]] = []
    for i, spec in enumerate(specs):
        world = load_world(spec, cfg.world)
        rng = np.random.default_rng(seed + i)
        drive = drive_route(world.grid, world.route, speed_mps=speed_mps, rng=rng, camera=cfg.camera,
                            depth_filter=cfg.depth_filter, mapper=cfg.mapper, keep_snapshots=True)
        final = drive.observed
        snaps = drive.snapshots[:-1] or drive.snapshots  # the last publication is the final map itself
        inputs = np.stack([input_window(s.grid, s.pose_world, cfg.submap).data for s in snaps])
        targets = np.stack([output_window(final, s.pose_world, cfg.submap).data for s in snaps])
        name, digest = write_shard(out_dir, i, inputs, targets)
        shards.append({"file": name, "world": spec, "n": len(snaps), "sha256": digest})
        world_seed = parse_spec(spec).seed
        samples += [{"world": spec, "seed": world_seed,
                     "pose": [round(s.pose_world.x, 4), round(s.pose_world.y, 4), round(s.pose_world.yaw, 5)],
                     "time_s": round(s.stamp_s, 4), "shard": name, "index": k}
                    for k, s in enumerate(snaps)]
        log.info("%s: %d samples", spec, len(snaps))
        if progress is not None:
            progress(spec, len(snaps))
    manifest = write_manifest(out_dir, shards, samples, cfg.submap.input_cells, cfg.submap.output_cells,
                              cfg.mapper.resolution_m,
                              {"speed_mps": speed_mps, "noise_seed": seed,
                               "robot_aligned": cfg.submap.robot_aligned,
                               # the filter shapes the observed inputs (the loop's must match)
                               "depth_filter": asdict(cfg.depth_filter)})
    return CollectSummary(out_dir, len(samples), len(specs), manifest)
