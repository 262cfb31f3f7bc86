"""Settings from PREDNAV_* variables (flags win), loopback by default, and the generated token."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from server.settings import Settings, resolve_token
from stack.core import ConfigError


def test_defaults_bind_loopback() -> None:
    s = Settings.from_env({})
    assert (s.host, s.port, s.viser_port) == ("127.0.0.1", 8000, 8080)
    assert s.home == Path("prednav-data").resolve() and s.cors_origins == () and s.token is None


def test_environment_and_flags(tmp_path: Path) -> None:
    env = {"PREDNAV_HOME": str(tmp_path), "PREDNAV_PORT": "9001", "PREDNAV_VISER_PORT": "9002",
           "PREDNAV_HOST": "0.0.0.0", "PREDNAV_TOKEN": "s3cret-token-0123",
           "PREDNAV_CORS_ORIGINS": "http://a, http://b",
           "OTHER": "x"}
    s = Settings.from_env(env)
    assert (s.home, s.port, s.viser_port, s.host, s.token) == (tmp_path, 9001, 9002, "0.0.0.0", "s3cret-token-0123")
    assert s.cors_origins == ("http://a", "http://b") and s.db_path == tmp_path / "prednav.sqlite"
    assert Settings.from_env(env, port=7000, host=None).port == 7000


@pytest.mark.parametrize(("env", "match"), [({"PREDNAV_PORT": "http"}, "PREDNAV_PORT='http': expected int"),
                                            ({"PREDNAV_PORT": "70000"}, "Settings.port"),
                                            ({"PREDNAV_TOKEN": "short"}, "at least 16 characters"),
                                            ({"PREDNAV_WORKER_SETUP_TIMEOUT_S": "0"}, "WORKER_SETUP_TIMEOUT_S")])
def test_bad_settings_name_the_variable(env: dict[str, str], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        Settings.from_env(env)


def test_the_watchdogs_bounds_come_from_the_environment() -> None:
    s = Settings.from_env({"PREDNAV_WORKER_HANG_TIMEOUT_S": "0.3", "PREDNAV_WORKER_SETUP_TIMEOUT_S": "8"})
    assert (s.worker_hang_timeout_s, s.worker_setup_timeout_s) == (0.3, 8.0)
    assert (Settings().worker_hang_timeout_s, Settings().worker_setup_timeout_s) == (0.4, 5.0)


def test_token_generated_once_into_the_data_dir(tmp_path: Path) -> None:
    s = Settings(home=tmp_path)
    token, new = resolve_token(s)
    assert new and len(token) >= 32
    assert stat.S_IMODE(s.token_path.stat().st_mode) == 0o600
    assert resolve_token(s) == (token, False)
    assert resolve_token(Settings(home=tmp_path, token="given-token-0123456")) == ("given-token-0123456", False)


def test_the_apps_data_dir_is_the_one_its_models_come_from(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from fastapi.testclient import TestClient

    from server.app import create_app
    from stack.core.config import PredictionConfig, SubmapConfig
    from stack.prediction.checkpoint import model_meta, save_checkpoint
    from stack.prediction.registry import register
    from stack.prediction.unet import UNet

    home, elsewhere = tmp_path / "home", tmp_path / "elsewhere"
    config = PredictionConfig(width=0.0625)
    for d, model_id in ((home, "mine"), (elsewhere, "not-mine")):
        pt = d / "models" / f"{model_id}.pt"
        meta = {"model": model_meta(config, SubmapConfig())}
        save_checkpoint(pt, UNet(config), meta)
        register(pt, model_id, meta, d)
    monkeypatch.setenv("PREDNAV_HOME", str(elsewhere))  # ignored: the app reads Settings.home only
    app = create_app(Settings(home=home, token="given-token-0123456", start_worker=False))
    with TestClient(app) as client:
        ids = [m["id"] for m in client.get("/api/models").json()]
        assert "mine" in ids and "not-mine" not in ids
        r = client.post("/api/trials", json={"world": "straight:1", "prediction": "not-mine"},
                        headers={"Authorization": "Bearer given-token-0123456"})
        assert r.status_code == 422 and "mine" in r.json()["valid"]
    assert (home / "prednav.sqlite").is_file() and (home / "logs").is_dir()
