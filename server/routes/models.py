"""GET /api/models: the predictors a trial's ``prediction`` may name (built-in modes, registry models)."""

from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import select
from sqlalchemy.orm import Session

from server.deps import SessionDep, SettingsDep
from server.registry import ModelInfo, available_models
from server.schemas import ModelPublic
from server.tables import Model

router = APIRouter(tags=["models"])


def sync_models(session: Session, infos: list[ModelInfo]) -> None:
    """Upsert what the registry offers now into the models table (rows are never deleted: trials cite them)."""
    for m in infos:
        row = session.get(Model, m.id)
        if row is None:
            session.add(Model(id=m.id, kind=m.kind, description=m.description, path=m.path, info=m.info or None))
        else:
            row.kind, row.description, row.path = m.kind, m.description, m.path
    session.commit()


@router.get("/models", operation_id="listModels", summary="List prediction models")
def list_models(session: SessionDep, settings: SettingsDep) -> list[ModelPublic]:
    """The models available now in the server's data dir, in the registry's order (built-in modes first)."""
    infos = available_models(settings.home)
    sync_models(session, infos)
    rows = {r.id: r for r in session.scalars(select(Model).where(Model.id.in_([m.id for m in infos])))}
    return [ModelPublic(id=m.id, kind=m.kind, description=m.description, path=m.path,
                        created_at=rows[m.id].created_at) for m in infos]
