"""Alembic owns the schema: an empty database upgrades to head, matches the models, downgrades."""

from __future__ import annotations

from pathlib import Path

from alembic import command
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import create_engine, inspect, text

from server import db
from server.tables import Base


def test_upgrade_to_head_matches_models_and_downgrades(tmp_path: Path) -> None:
    url = db.sqlite_url(tmp_path / "m.sqlite")
    db.migrate(url)
    engine = create_engine(url)
    with engine.connect() as conn:
        ctx = MigrationContext.configure(conn, opts={"render_as_batch": True})
        assert compare_metadata(ctx, Base.metadata) == []
        assert {"trials", "experiments", "models"} <= set(inspect(conn).get_table_names())
    command.downgrade(db.alembic_config(url), "base")
    with engine.connect() as conn:
        assert set(inspect(conn).get_table_names()) == {"alembic_version"}
    engine.dispose()


def test_engine_uses_wal_and_busy_timeout(tmp_path: Path) -> None:
    engine = db.make_engine(db.sqlite_url(tmp_path / "w.sqlite"))
    with engine.connect() as conn:
        assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert conn.execute(text("PRAGMA busy_timeout")).scalar() == db.BUSY_TIMEOUT_MS
    engine.dispose()


def test_one_head_and_rows_from_before_provenance_become_server_trials(tmp_path: Path) -> None:
    """The chain has one head; a trial stored before 0003 (trial provenance) reads as a server trial."""
    from alembic.script import ScriptDirectory

    url = db.sqlite_url(tmp_path / "p.sqlite")
    assert len(ScriptDirectory.from_config(db.alembic_config(url)).get_heads()) == 1
    db.migrate(url, "0001")
    engine = create_engine(url)
    with engine.begin() as conn:
        conn.execute(text("INSERT INTO trials (state, priority, name, vehicle, world, v_max, prediction, seed, pace, "
                          "config, notes, message, created_at) VALUES ('done', 0, '', 'sim', 'straight:1', 2.0, "
                          "'none', 0, 0.0, '{}', '', '', '2026-01-01 00:00:00')"))
    db.migrate(url)
    with engine.connect() as conn:
        row = conn.execute(text("SELECT source, code_version, overrides FROM trials")).one()
    assert tuple(row) == ("server", None, None)
    engine.dispose()


def test_upgrade_from_0003_keeps_rows_and_fills_the_reason_from_their_metrics(tmp_path: Path) -> None:
    """0004 (trial reason): every row survives, its columns unchanged; a row whose metrics carried a
    reason gets it in the new column, the others (no metrics, or no reason in them) get NULL."""
    url = db.sqlite_url(tmp_path / "r.sqlite")
    db.migrate(url, "0003")
    engine = create_engine(url)
    metrics = ['{"outcome": "planner_failure", "reason": "no_path", "replans": 3}',  # a failure
               '{"outcome": "success", "reason": null, "replans": 9}', None]  # a success; an error row
    with engine.begin() as conn:
        for i, m in enumerate(metrics):
            conn.execute(text("INSERT INTO trials (state, priority, name, vehicle, world, v_max, prediction, seed, "
                              "pace, config, notes, message, created_at, source, metrics) VALUES ('done', 0, :name, "
                              "'sim', 'straight:1', 2.0, 'none', :seed, 0.0, '{}', 'n', 'm', '2026-01-01 00:00:00', "
                              "'cli', :metrics)"), {"name": f"t{i}", "seed": i, "metrics": m})
        before = conn.execute(text("SELECT * FROM trials ORDER BY id")).all()
    db.migrate(url)
    with engine.connect() as conn:
        after = conn.execute(text("SELECT * FROM trials ORDER BY id")).mappings().all()
    assert len(after) == len(before) == 3
    assert [tuple(r[k] for k in r if k != "reason") for r in after] == [tuple(r) for r in before]
    assert [r["reason"] for r in after] == ["no_path", None, None]
    command.downgrade(db.alembic_config(url), "0003")
    with engine.connect() as conn:
        assert len(conn.execute(text("SELECT id FROM trials")).all()) == 3
    engine.dispose()
