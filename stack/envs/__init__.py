"""Gymnasium environments of prednav (the optional ``[gym]`` extra: ``pip install 'prednav[gym]'``).

``import stack.envs`` registers them, after which ``gymnasium.make(ENV_ID, **kwargs)`` builds one:

- ``prednav/Navigate-v0``: drive from a world's start to its goal; observation state + depth by
  default (``NavigateEnv``; docs/gym.md).
- ``prednav/NavigateMap-v0``: the same with the observed-map window (state + map, the mapper
  running): the paper's perception, slower.

gymnasium is imported only in this package (an import-linter contract in pyproject.toml).
"""

from __future__ import annotations

import gymnasium

from stack.envs.config import ACTION_MODES, OBSERVATION_KEYS, NavigateConfig
from stack.envs.navigate import STATE_FIELDS, NavigateEnv

ENV_IDS: dict[str, dict[str, object]] = {
    "prednav/Navigate-v0": {},
    "prednav/NavigateMap-v0": {"observation": ("state", "map")},
}

for _id, _kwargs in ENV_IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point="stack.envs.navigate:NavigateEnv", kwargs=dict(_kwargs))

__all__ = ["ACTION_MODES", "ENV_IDS", "OBSERVATION_KEYS", "STATE_FIELDS", "NavigateConfig", "NavigateEnv"]
