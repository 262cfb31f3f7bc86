"""GET /api/missions: the mission (one trial) and experiment (batch) files in the missions folder."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter

from server.deps import SettingsDep
from server.registry import prediction_modes
from server.schemas import MissionPublic
from server.specs import check_runnable, mission_files, mission_kind
from stack.core import PrednavError
from stack.runtime.missions import load_experiment, load_mission

router = APIRouter(tags=["missions"])


@router.get("/missions", operation_id="listMissions", summary="List mission and experiment files")
def list_missions(settings: SettingsDep) -> list[MissionPublic]:
    """The files, and for each one that cannot run on this server (it does not load, names a
    prediction mode this server lacks, or asks for more than its v_max ceiling) the reason in
    ``error``: the same checks POST /api/trials and /api/experiments make."""
    out = []
    modes = prediction_modes(settings.home)
    for name, path in mission_files(settings.missions_dir).items():
        kind = mission_kind(path)
        try:
            if kind == "mission":
                m = load_mission(path)
                item = MissionPublic(name=name, kind="mission", description=_description(path), world=m.world.label,
                                     v_max=m.v_max, prediction=m.prediction)
                needs = [(m.prediction, m.v_max)]
            else:
                e = load_experiment(path)
                item = MissionPublic(name=name, kind="experiment", description=e.description,
                                     cells=len(e.cells), trials=e.trials)
                needs = [(c.prediction, c.v_max) for c in e.cells]
        except PrednavError as exc:
            out.append(MissionPublic(name=name, kind=kind, error=str(exc)))
            continue
        item.error = _cannot_run(needs, modes, settings.v_max_ceiling)
        out.append(item)
    return out


def _cannot_run(needs: list[tuple[str, float]], modes: list[str], ceiling: float) -> str | None:
    """Why a file's (prediction, v_max) pairs cannot run here (the POST routes' check), or None."""
    try:
        check_runnable(needs, modes, ceiling)
    except PrednavError as exc:
        return f"cannot run on this server: {exc}"
    return None


def _description(path: Path) -> str:
    import tomllib

    try:
        return str(tomllib.loads(path.read_text()).get("description", ""))
    except (OSError, tomllib.TOMLDecodeError):
        return ""
