"""GET /api/missions: the mission (one trial) and experiment (batch) files in the missions folder."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter

from server.deps import SettingsDep
from server.schemas import MissionPublic
from server.specs import mission_files, mission_kind
from stack.core import PrednavError
from stack.runtime.missions import load_experiment, load_mission

router = APIRouter(tags=["missions"])


@router.get("/missions")
def list_missions(settings: SettingsDep) -> list[MissionPublic]:
    out = []
    for name, path in mission_files(settings.missions_dir).items():
        kind = mission_kind(path)
        try:
            if kind == "mission":
                m = load_mission(path)
                out.append(MissionPublic(name=name, kind="mission", description=_description(path), world=m.world.label,
                                         v_max=m.v_max, prediction=m.prediction))
            else:
                e = load_experiment(path)
                out.append(MissionPublic(name=name, kind="experiment", description=e.description,
                                         cells=len(e.cells), trials=e.trials))
        except PrednavError as exc:
            out.append(MissionPublic(name=name, kind=kind, error=str(exc)))
    return out


def _description(path: Path) -> str:
    import tomllib

    try:
        return str(tomllib.loads(path.read_text()).get("description", ""))
    except (OSError, tomllib.TOMLDecodeError):
        return ""
