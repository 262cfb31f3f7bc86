"""Issue 22, part B, reproduced: what a hostile or careless client sends gets a 4xx JSON answer
naming the field, never a 500 (non-finite numbers, lone surrogates, huge ids, loose types); the
shipped experiment files run over REST when the server has their models (and /api/missions says
when it does not); a bad database stops ``prednav serve`` with one clear line and touches
nothing; /api/stream refuses other web pages; wrong tokens back off; half a body is cut.

The ASGI client where no socket is involved; a real uvicorn on 127.0.0.1 for the WebSocket and
the partial body; a real ``prednav serve`` subprocess for the bad databases.
"""

from __future__ import annotations

import json
import os
import socket
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import uvicorn
from fastapi.testclient import TestClient
from server_helpers import AUTH, TOKEN, make_settings, wait_for

from server.app import create_app
from server.settings import Settings
from stack.core import ConfigError

JSON = {**AUTH, "Content-Type": "application/json"}
NON_FINITE = ["NaN", "Infinity", "-Infinity", "1e309", "-1e309"]


def strict_json(text: str) -> Any:
    """``text`` parsed as JSON proper (RFC 8259): NaN/Infinity refused."""
    def refuse(name: str) -> Any:
        raise AssertionError(f"the answer holds {name}, which is not JSON")
    return json.loads(text, parse_constant=refuse)


def refused(api: TestClient, method: str, url: str, body: str | None, field: list[Any],
            code: int = 422) -> dict[str, Any]:
    """Send ``body`` (raw JSON text); the answer is ``code`` with JSON naming ``field`` in a loc."""
    r = api.request(method, url, content=body, headers=JSON)
    assert r.status_code == code, r.text
    data = strict_json(r.text)
    r.text.encode("utf-8")  # the answer is valid UTF-8 text
    locs = [e["loc"] for e in data["detail"]]
    assert any(loc[-len(field):] == field for loc in locs), (field, locs)
    return data


# ---------------------------------------------------------------- item 4: non-finite numbers

NUMBER_FIELDS = [  # (method, url, body with {} where the number goes, the field's loc)
    ("POST", "/api/trials", '{{"mission": "short", "v_max": {}}}', ["v_max"]),
    ("POST", "/api/trials", '{{"world": "straight:1", "timeout_s": {}}}', ["timeout_s"]),
    ("POST", "/api/trials", '{{"world": "small_house", "start": [{}, 0, 0], "goal": [1, 1]}}', ["start", 0]),
    ("POST", "/api/trials", '{{"world": "small_house", "start": [0, 0, {}], "goal": [1, 1]}}', ["start", 2]),
    ("POST", "/api/trials", '{{"world": "small_house", "start": [0, 0, 0], "goal": [1, {}]}}', ["goal", 1]),
    ("PUT", "/api/v_max", '{{"v_max": {}}}', ["v_max"]),
    ("PUT", "/api/goal", '{{"goal": [{}, 1]}}', ["goal", 0]),
    ("POST", "/api/experiments", '{{"worlds": ["straight"], "cells": [{{"v_max": {}}}]}}', ["cells", 0, "v_max"]),
    ("POST", "/api/experiments", '{{"worlds": ["straight"], "matrix": {{"prediction": ["none"], "v_max": [{}]}}}}',
     ["matrix", "v_max", 0]),
    ("POST", "/api/experiments", '{{"file": "tiny", "timeout_s": {}}}', ["timeout_s"]),
]


@pytest.mark.parametrize("value", NON_FINITE)
@pytest.mark.parametrize(("method", "url", "template", "field"), NUMBER_FIELDS)
def test_non_finite_numbers_are_a_422_naming_the_field(api: TestClient, method: str, url: str, template: str,
                                                       field: list[Any], value: str) -> None:
    data = refused(api, method, url, template.format(value), field)
    echoed = [e.get("input") for e in data["detail"]]
    assert any(isinstance(v, str) and v.lstrip("-") in ("nan", "inf") for v in echoed), echoed
    assert api.get("/api/trials").json()["total"] == 0


# ---------------------------------------------------------------- item 4: lone surrogates

def _done_trial(api: TestClient) -> int:
    tid = api.post("/api/trials", json={"world": "straight:1", "timeout_s": 3.0}, headers=AUTH).json()["id"]
    assert api.post(f"/api/trials/{tid}/abort", headers=AUTH).status_code == 200
    return int(tid)


@pytest.mark.parametrize(("method", "url", "body", "field"), [
    ("POST", "/api/trials", '{"world": "straight:1", "name": "run \\ud800"}', ["name"]),
    ("POST", "/api/trials", '{"world": "straight:1", "name": "\\udfff\\ud800"}', ["name"]),
    ("POST", "/api/trials", '{"mission": "\\ud800"}', ["mission"]),
    ("POST", "/api/trials", '{"world": "straight:1", "\\ud800": 1}', ["body"]),  # a key: pydantic names the body
    ("PUT", "/api/trials/{tid}/outcome", '{"outcome": "success", "notes": "slid \\ud800"}', ["notes"]),
    ("POST", "/api/experiments", '{"file": "tiny", "name": "\\ud800"}', ["name"]),
    ("POST", "/api/experiments", '{"worlds": ["straight"], "description": "\\ud800",'
     ' "matrix": {"prediction": ["none"], "v_max": [2]}}', ["description"]),
    ("POST", "/api/experiments", '{"worlds": ["straight"], "cells": [{"label": "\\ud800"}]}',
     ["cells", 0, "label"]),
])
def test_lone_surrogates_are_a_422_naming_the_field(api: TestClient, method: str, url: str, body: str,
                                                    field: list[Any]) -> None:
    if "{tid}" in url:
        url = url.format(tid=_done_trial(api))
    data = refused(api, method, url, body, field)
    assert "\ud800" not in json.dumps(data, ensure_ascii=False)  # echoed as an escape, not the raw code unit


# ---------------------------------------------------------------- item 4: ids bounded everywhere

def id_routes(api: TestClient) -> list[tuple[str, str, str]]:
    """(method, url with {} for the id, the id's name) of every operation with an id in its path."""
    out = []
    for path, item in api.get("/openapi.json").json()["paths"].items():
        for name in ("trial_id", "experiment_id"):
            if "{" + name + "}" in path:
                out += [(m.upper(), path.replace("{" + name + "}", "{}"), name) for m in item]
    return out


def test_every_id_route_is_covered(api: TestClient) -> None:
    urls = {url for _, url, _ in id_routes(api)}
    assert {"/api/trials/{}", "/api/trials/{}/replay", "/api/trials/{}/outcome", "/api/experiments/{}/abort",
            "/api/experiments/{}/summary.csv"} <= urls, urls


@pytest.mark.parametrize("bad", ["9223372036854775808", "9223372036854775807", str(2**53 + 1), "-1", "0",
                                 "1e3", "99999999999999999999999999999999999999"])
def test_ids_out_of_range_are_a_422_naming_the_id(api: TestClient, bad: str) -> None:
    for method, url, name in id_routes(api):
        body = '{"outcome": "success"}' if url.endswith("outcome") else None
        refused(api, method, url.format(bad), body, [name])


def test_ids_in_range_but_unknown_are_a_404(api: TestClient) -> None:
    for method, url, _ in id_routes(api):
        if url.endswith("replay"):
            continue  # no 3D view in this app: a 409 that says so (server/routes/viewer.py)
        body = '{"outcome": "success"}' if url.endswith("outcome") else None
        r = api.request(method, url.format(2**53), content=body, headers=JSON)
        assert r.status_code in (404, 422) and r.status_code < 500, (url, r.text)
        if r.status_code == 422:  # a body this route needs and did not get; not the id
            assert all(e["loc"][0] == "body" for e in r.json()["detail"]), (url, r.text)


@pytest.mark.parametrize(("query", "field"), [("v_max=nan", "v_max"), ("v_max_min=inf", "v_max_min"),
                                              ("experiment_id=9223372036854775808", "experiment_id"),
                                              ("offset=9223372036854775808", "offset")])
def test_query_numbers_are_bounded(api: TestClient, query: str, field: str) -> None:
    r = api.get(f"/api/trials?{query}")
    assert r.status_code == 422 and strict_json(r.text)["detail"][0]["loc"] == ["query", field], r.text


# ---------------------------------------------------------------- item 6: strict types on safety limits

@pytest.mark.parametrize(("method", "url", "body", "field"), [
    ("PUT", "/api/v_max", '{"v_max": true}', ["v_max"]),
    ("PUT", "/api/v_max", '{"v_max": "3"}', ["v_max"]),
    ("PUT", "/api/v_max", '{"v_max": [3]}', ["v_max"]),
    ("PUT", "/api/goal", '{"goal": ["1", 2]}', ["goal", 0]),
    ("PUT", "/api/goal", '{"goal": [true, 2]}', ["goal", 0]),
    ("POST", "/api/trials", '{"world": "straight:1", "v_max": true}', ["v_max"]),
    ("POST", "/api/trials", '{"world": "straight:1", "v_max": "2.5"}', ["v_max"]),
    ("POST", "/api/trials", '{"world": "straight:1", "timeout_s": "3"}', ["timeout_s"]),
    ("POST", "/api/trials", '{"world": "straight:1", "seed": "3"}', ["seed"]),
    ("POST", "/api/trials", '{"world": "straight:1", "seed": true}', ["seed"]),
    ("POST", "/api/trials", '{"world": "small_house", "start": [0, "0", 0], "goal": [1, 1]}', ["start", 1]),
    ("POST", "/api/trials", '{"world": "small_house", "start": [0, 0, false], "goal": [1, 1]}', ["start", 2]),
    ("POST", "/api/experiments", '{"worlds": ["straight"], "cells": [{"v_max": "3"}]}', ["cells", 0, "v_max"]),
    ("POST", "/api/experiments", '{"file": "tiny", "trials": true}', ["trials"]),
])
def test_safety_limits_take_numbers_only(api: TestClient, method: str, url: str, body: str,
                                         field: list[Any]) -> None:
    refused(api, method, url, body, field)


def test_integers_are_still_numbers(api: TestClient) -> None:
    r = api.post("/api/trials", json={"world": "straight:1", "v_max": 2, "timeout_s": 3}, headers=AUTH)
    assert r.status_code == 201 and r.json()["v_max"] == 2.0, r.text
    r = api.put("/api/v_max", json={"v_max": 2}, headers=AUTH)  # valid: refused only as nothing runs
    assert r.status_code == 409, r.text


# ---------------------------------------------------------------- item 7: shipped experiment files over REST

SHIPPED_EXPERIMENTS = ["table1", "ablations", "speed_sweep", "zero_shot_4mps", "nopred_vs_known", "filter_ablation"]


def install_tiny_model(home: Path, model_id: str) -> None:
    """An untrained small U-Net registered as ``model_id`` in ``home``'s registry (as training would)."""
    from stack.core.config import PredictionConfig, SubmapConfig
    from stack.prediction.checkpoint import model_meta, save_checkpoint
    from stack.prediction.registry import models_dir, register
    from stack.prediction.unet import UNet

    config = PredictionConfig(width=0.0625)
    path = models_dir(home) / f"{model_id}.pt"
    meta = {"model": model_meta(config, SubmapConfig()), "train": {"loss": "class_balanced"}}
    save_checkpoint(path, UNet(config), meta)
    register(path, model_id, meta, home)


@pytest.fixture
def shipped(tmp_path: Path) -> Iterator[TestClient]:
    """An app on the shipped missions folder whose data dir has the models the files name."""
    home = tmp_path / "home"
    for model_id in ("fine-tuned", "unet-w0125-ce"):
        install_tiny_model(home, model_id)
    with TestClient(create_app(Settings(home=home, token=TOKEN, start_worker=False))) as client:
        yield client


def test_every_shipped_experiment_runs_over_rest_when_its_models_exist(shipped: TestClient) -> None:
    listed = {m["name"]: m for m in shipped.get("/api/missions").json()}
    for name in SHIPPED_EXPERIMENTS:
        assert listed[name]["kind"] == "experiment" and listed[name]["error"] is None, listed[name]
        r = shipped.post("/api/experiments", json={"file": name, "trials": 1}, headers=AUTH)
        assert r.status_code == 201, (name, r.text)
        assert r.json()["n_trials"] == listed[name]["cells"]
    assert all(m["error"] is None for m in listed.values()), [m for m in listed.values() if m["error"]]


def test_zero_shot_is_a_mode_of_the_server_and_of_the_loop(api: TestClient) -> None:
    from stack.runtime.predictors import prediction_modes

    assert "zero-shot" in [m["id"] for m in api.get("/api/models").json()]
    assert "zero-shot" in prediction_modes(None)  # the list the loop (make_predictor) and the CLI check
    r = api.post("/api/trials", json={"world": "straight:1", "prediction": "zero-shot"}, headers=AUTH)
    assert r.status_code == 201, r.text


def test_files_that_cannot_run_here_say_so_in_the_listing(tmp_path: Path) -> None:
    settings = Settings(home=tmp_path / "home", token=TOKEN, start_worker=False, v_max_ceiling=3.5)
    with TestClient(create_app(settings)) as api:
        listed = {m["name"]: m for m in api.get("/api/missions").json()}
        assert "unknown prediction mode 'fine-tuned'" in listed["table1"]["error"]
        assert "unknown prediction mode 'unet-w0125-ce'" in listed["ablations"]["error"]
        assert "v_max must be in (0, 3.5]" in listed["zero_shot_4mps"]["error"]  # 4 m/s over this ceiling
        assert listed["l_turn_3mps"]["error"] is None
        for name in ("table1", "ablations", "zero_shot_4mps"):
            r = api.post("/api/experiments", json={"file": name}, headers=AUTH)
            assert r.status_code == 422 and r.json()["detail"] in listed[name]["error"], r.text


# ---------------------------------------------------------------- item 8: a bad database at start-up

def _serve(home: Path, *, as_user: int | None = None) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "PREDNAV_HOME"}
    env.update(PREDNAV_TOKEN=TOKEN, PREDNAV_VISER_PORT="0", PYTHONDONTWRITEBYTECODE="1")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    return subprocess.run([sys.executable, "-m", "stack.cli", "serve", "--home", str(home), "--port", str(port)],
                          env=env, capture_output=True, text=True, timeout=120, cwd=home.parent,
                          user=as_user)


def _damaged_page(path: Path) -> None:
    """A SQLite file (header intact) whose table pages are overwritten: 'malformed' to SQLite."""
    con = sqlite3.connect(path)
    con.execute("PRAGMA journal_mode=DELETE")
    con.execute("CREATE TABLE t (x BLOB)")
    con.executemany("INSERT INTO t VALUES (?)", [(os.urandom(200),) for _ in range(200)])
    con.commit()
    con.close()
    data = bytearray(path.read_bytes())
    data[4096 + 8: 4096 * 3] = b"\xa5" * (4096 * 2 - 8)
    path.write_bytes(bytes(data))


@pytest.mark.parametrize(("damage", "match"), [
    (lambda p: p.write_bytes(b"this is not a database\n" * 40), "is not a SQLite file (corrupt header)"),
    (_damaged_page, "is damaged"),
    (lambda p: p.write_bytes(b""), "is empty (0 bytes)"),
], ids=["corrupt-header", "malformed-page", "zero-bytes"])
def test_serve_refuses_a_bad_database_and_touches_nothing(tmp_path: Path, damage: Any, match: str) -> None:
    home = tmp_path / "home"
    home.mkdir()
    db = home / "prednav.sqlite"
    damage(db)
    before = db.read_bytes()
    files_before = sorted(p.name for p in home.iterdir())
    r = _serve(home)
    assert r.returncode != 0, r.stderr[-2000:]
    lines = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert str(db) in lines[0] and match in lines[0] and "nothing was changed" in lines[0], lines
    assert "mv " in lines[0]  # and says what to do
    assert db.read_bytes() == before and sorted(p.name for p in home.iterdir()) == files_before


def test_serve_refuses_a_read_only_data_dir(tmp_path: Path) -> None:
    # file modes do not stop root, so the data dir is a tmpfs remounted read-only (needs root)
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root / CAP_SYS_ADMIN): no read-only data dir to test with")
    try:
        home = mnt / "home"
        home.mkdir()
        db = home / "prednav.sqlite"
        con = sqlite3.connect(db)
        con.execute("CREATE TABLE t (x)")
        con.commit()
        con.close()
        before = db.read_bytes()
        subprocess.run(["mount", "-o", "remount,ro", str(mnt)], check=True)
        r = _serve(home)
        assert r.returncode != 0, r.stderr[-2000:]
        lines = [ln for ln in r.stderr.splitlines() if "error" in ln]
        assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
        assert str(home) in lines[0] and "cannot be written" in lines[0] and "read-only" in lines[0], lines
        assert db.read_bytes() == before
    finally:
        subprocess.run(["umount", str(mnt)], check=True)


# ---------------------------------------------------------------- item 9: tokens, origins, partial bodies

def test_a_short_token_is_refused_with_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="at least 16 characters"):
        Settings(home=tmp_path, token="8-chars!")
    with pytest.raises(ConfigError, match="PREDNAV_TOKEN"):
        Settings.from_env({"PREDNAV_TOKEN": "0123456789abcde"})
    (tmp_path / "token").write_text("short-one\n")
    from server.settings import resolve_token

    with pytest.raises(ConfigError, match="delete the file"):
        resolve_token(Settings(home=tmp_path))
    assert (tmp_path / "token").read_text() == "short-one\n"  # not replaced behind the operator's back


def test_wrong_tokens_back_off_per_client(tmp_path: Path) -> None:
    app = create_app(make_settings(tmp_path / "home", start_worker=False, auth_free_failures=3))
    wrong = {"Authorization": "Bearer " + "x" * 20}
    with TestClient(app) as api:
        codes = [api.post("/api/estop/clear", headers=wrong).status_code for _ in range(4)]
        assert codes == [401, 401, 401, 401]  # the 4th wrong one starts a 1 s wait
        r = api.post("/api/estop/clear", headers=AUTH)  # even the right token waits (no oracle)
        assert r.status_code == 429 and int(r.headers["Retry-After"]) >= 1 and "retry in" in r.json()["detail"]
        assert api.get("/api/status").status_code == 200  # reads need no token and are not held
        wait_for(lambda: api.post("/api/estop/clear", headers=AUTH).status_code == 200, 5, "the back-off to end")
        assert api.post("/api/estop/clear", headers=wrong).status_code == 401  # the count was reset


class LiveApp:
    """``create_app`` under a real uvicorn on 127.0.0.1 (a thread), no worker."""

    def __init__(self, settings: Settings) -> None:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        config = uvicorn.Config(create_app(settings), host="127.0.0.1", port=self.port, log_level="warning",
                                ws="websockets")
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def __enter__(self) -> LiveApp:
        self.thread.start()
        wait_for(lambda: self.server.started, 30, "uvicorn started")
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(10)


@pytest.fixture
def live_app(tmp_path: Path) -> Iterator[LiveApp]:
    with LiveApp(make_settings(tmp_path / "home", start_worker=False, body_timeout_s=1.0,
                               allowed_hosts=("prednav.lab",))) as app:
        yield app


def _ws(port: int, headers: dict[str, str]) -> str:
    """The status line's code of a /api/stream upgrade sent with exactly these headers (raw socket:
    a WebSocket client library sets Host itself)."""
    headers = {"Host": f"127.0.0.1:{port}", **headers}
    lines = ["GET /api/stream HTTP/1.1", *(f"{k}: {v}" for k, v in headers.items()), "Upgrade: websocket",
             "Connection: Upgrade", "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==", "Sec-WebSocket-Version: 13"]
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        answer = s.recv(4096)
    return {b"101": "open", b"403": "refused 403"}.get(answer.split(b" ")[1], answer[:80].decode())


def test_stream_websocket_checks_origin_and_host(live_app: LiveApp) -> None:
    port = live_app.port
    assert _ws(port, {}) == "open"  # a script: no Origin
    assert _ws(port, {"Origin": f"http://127.0.0.1:{port}"}) == "open"  # the console itself
    assert _ws(port, {"Origin": "http://evil.example"}) == "refused 403"  # another page the operator has open
    assert _ws(port, {"Origin": f"http://127.0.0.1:{port + 1}"}) == "refused 403"  # another local app
    # DNS rebinding: the page's own name resolves to the server, so Host and Origin agree
    assert _ws(port, {"Host": f"evil.example:{port}", "Origin": f"http://evil.example:{port}"}) == "refused 403"
    assert _ws(port, {"Host": f"prednav.lab:{port}", "Origin": f"http://prednav.lab:{port}"}) == "open"
    assert _ws(port, {"Host": f"localhost:{port}", "Origin": f"http://localhost:{port}"}) == "open"


def test_a_partial_body_is_cut_after_the_timeout(live_app: LiveApp) -> None:
    with socket.create_connection(("127.0.0.1", live_app.port), timeout=10) as s:
        s.sendall(b"POST /api/trials HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " + TOKEN.encode() +
                  b"\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{\"world\": ")
        t0 = time.monotonic()
        answer = b""
        while chunk := s.recv(4096):  # until the server closes the connection
            answer += chunk
        waited = time.monotonic() - t0
    assert answer.startswith(b"HTTP/1.1 408"), answer[:200]
    assert b"did not arrive within 1 s" in answer
    assert waited < 8, waited


def test_no_absolute_server_paths_in_models_and_worlds(api: TestClient) -> None:
    root = str(Path(__file__).resolve().parents[2])
    models = api.get("/api/models").json()
    assert [m["path"] for m in models if m["id"] == "unet-w0125-shipped"] == [
        "package:stack/prediction/models/unet-w0125-shipped.pt"]
    world = api.get("/api/worlds/small_house").json()
    assert world["source"].startswith("package:stack/world/maps/")
    for text in (json.dumps(models), json.dumps(world)):
        assert root not in text and str(api.app.state.settings.home) not in text


def _listening_addresses(port: int) -> set[str]:
    """IPv4 addresses with a socket listening on ``port`` (Linux /proc/net/tcp)."""
    out = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        addr, hex_port = local.split(":")
        if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
            out.add(socket.inet_ntoa(bytes.fromhex(addr)[::-1]))
    return out


def test_the_3d_view_binds_loopback_even_when_the_api_does_not(tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        viser_port = s.getsockname()[1]
    settings = make_settings(tmp_path / "home", start_worker=False, start_viewer=True, host="0.0.0.0",
                             viser_port=viser_port)
    with TestClient(create_app(settings)):
        wait_for(lambda: _listening_addresses(viser_port), 30, "the 3D view listening")
        assert _listening_addresses(viser_port) == {"127.0.0.1"}
