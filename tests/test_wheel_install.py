"""The package outside a checkout: the wheel carries its package data (console, migrations,
missions, the shipped model and maps), and a non-editable install of it runs ``prednav serve``.

The wheel is built from a copy of the sources (pyproject.toml, README.md, stack/, server/), so
the build leaves nothing in the checkout. The slow test installs it with ``--no-deps`` into a
fresh venv that sees the project venv's dependencies through a ``.pth`` path line (a plain path:
the editable install's own ``.pth`` files there are not executed, so ``stack`` and ``server``
come from the wheel), then starts the server from a directory outside the checkout.
"""

from __future__ import annotations

import importlib.util
import json
import logging
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import sysconfig
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from netwait import free_port as _free_port

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parents[1]
TOKEN = "wheel-test-token-0123"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
SHIPPED_MODEL = "unet-w0125-shipped"
# What a running install reads through importlib.resources; each must be in the wheel.
REQUIRED = ["server/webui/index.html", "server/migrations/env.py", "server/migrations/script.py.mako",
            f"stack/prediction/models/{SHIPPED_MODEL}.pt", f"stack/prediction/models/{SHIPPED_MODEL}.json",
            "stack/vehicle/vesc/racecar.toml"]


def _copy_sources(dest: Path) -> Path:
    """The files a wheel is built from, copied to ``dest`` (no caches, no data dirs, no build/)."""
    junk = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("stack", "server"):
        shutil.copytree(ROOT / name, dest / name, ignore=junk)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, dest / name)
    return dest


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The project's wheel, built once per module from a copy of the sources."""
    src = _copy_sources(tmp_path_factory.mktemp("src"))
    out = tmp_path_factory.mktemp("wheel")
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-index", "-q", "-w", str(out), str(src)]
    if importlib.util.find_spec("setuptools") is not None:
        cmd.insert(cmd.index("--no-deps"), "--no-build-isolation")  # offline: the venv's setuptools
    else:
        cmd.remove("--no-index")  # an isolated build fetches setuptools
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if done.returncode != 0:
        if "--no-build-isolation" not in cmd:
            pytest.skip(f"setuptools is not in this venv and an isolated build failed: {done.stderr[-500:]}")
        raise AssertionError(f"pip wheel failed:\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}")
    (whl,) = out.glob("prednav-*.whl")
    return whl


def test_wheel_contains_the_package_data(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = [n for n in REQUIRED if n not in names]
    assert not missing, f"not in the wheel: {missing}"
    assert any(n.startswith("server/migrations/versions/") and n.endswith(".py") for n in names)
    assert {Path(n).name for n in names if n.startswith("stack/missions/") and n.endswith(".toml")} == \
        {p.name for p in (ROOT / "stack" / "missions").glob("*.toml")}
    for ext in (".yaml", ".png"):  # every shipped map, its YAML and its image
        assert {n for n in names if n.startswith("stack/world/maps/") and n.endswith(ext)} == \
            {str(p.relative_to(ROOT)) for p in (ROOT / "stack" / "world" / "maps").rglob(f"*{ext}")}
    assert any(n.startswith("server/webui/js/") and n.endswith(".js") for n in names)
    assert any(n.startswith("server/webui/css/") and n.endswith(".css") for n in names)




def _wait(cond: Any, timeout_s: float, what: str) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def _clean_env() -> dict[str, str]:
    """This process's environment without anything that points at the checkout or a data dir."""
    return {k: v for k, v in os.environ.items() if not k.startswith("PREDNAV_") and k != "PYTHONPATH"}


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv with the wheel installed (no deps) and the project venv's site-packages on its path."""
    venv = tmp_path_factory.mktemp("venv")
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index",
                    "-q", str(wheel)], check=True, timeout=300, env=_clean_env())
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               check=True, capture_output=True, text=True).stdout.strip())
    deps = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    (site / "project_deps.pth").write_text("".join(f"{d}\n" for d in deps))  # plain path lines only
    return venv


@pytest.fixture(scope="module")
def served(installed: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    """``prednav serve`` of the installed package, from a cwd outside the checkout: (url, home)."""
    root = tmp_path_factory.mktemp("run")
    home, cwd = root / "home", root / "cwd"
    cwd.mkdir()
    port = _free_port()
    env = {**_clean_env(), "PREDNAV_TOKEN": TOKEN, "PREDNAV_VISER_PORT": str(_free_port())}
    logfile = root / "server.log"
    proc = subprocess.Popen([str(installed / "bin" / "prednav"), "serve", "--home", str(home), "--port", str(port)],
                            cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=logfile.open("ab"))
    url = f"http://127.0.0.1:{port}"

    def ready() -> bool:
        try:
            return bool(httpx.get(f"{url}/api/health", timeout=2).json()["worker"]["ready"])
        except (httpx.HTTPError, KeyError, ValueError):
            if proc.poll() is not None:
                raise AssertionError(logfile.read_text()[-4000:]) from None
            return False

    try:
        _wait(ready, 120, "the installed server and its worker")
        yield url, home
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        log.info("server log tail:\n%s", logfile.read_text()[-2000:])


@pytest.mark.slow
def test_the_installed_package_is_imported_from_the_venv(installed: Path, tmp_path: Path) -> None:
    code = ("import json, sys, stack, server; print(json.dumps([stack.__file__, server.__file__, "
            "[m for m in sys.modules if 'editable' in m]]))")
    done = subprocess.run([str(installed / "bin" / "python"), "-c", code], cwd=tmp_path, env=_clean_env(),
                          capture_output=True, text=True, check=True)
    stack_file, server_file, editable = json.loads(done.stdout)
    assert Path(stack_file).is_relative_to(installed) and Path(server_file).is_relative_to(installed)
    assert editable == []  # the checkout's editable finder did not run


@pytest.mark.slow
def test_installed_server_migrates_serves_the_console_and_runs_trials(installed: Path,
                                                                       served: tuple[str, Path]) -> None:
    url, home = served
    with httpx.Client(base_url=url, timeout=10) as c:
        health = c.get("/api/health").json()
        assert health["status"] == "ok" and health["database"] == "ok"
        with sqlite3.connect(home / "prednav.sqlite") as db:  # Alembic ran from the installed migrations
            (rev,) = db.execute("SELECT version_num FROM alembic_version").fetchone()
        from alembic.script import ScriptDirectory

        # the head of the checkout's migrations (read from their folder: importing ``server`` from
        # tests/ could find tests/server, a namespace package, instead)
        assert rev == ScriptDirectory(str(ROOT / "server" / "migrations")).get_current_head()

        page = c.get("/")
        index = next(installed.rglob("server/webui/index.html"))
        assert page.status_code == 200 and page.text == index.read_text()  # the console, not the placeholder
        assert "not installed yet" not in page.text

        missions = {m["name"] for m in c.get("/api/missions").json()}
        shipped = {p.stem for p in next(installed.rglob("stack/missions")).glob("*.toml")}
        assert shipped and shipped <= missions and "l_turn_3mps" in missions

        models = {m["id"]: m for m in c.get("/api/models").json()}
        assert models[SHIPPED_MODEL]["kind"] == "learned"
        # shown relative to the package (no absolute server paths), and that file is the installed one
        rel = models[SHIPPED_MODEL]["path"]
        assert rel.startswith("package:stack/"), rel
        assert any(p.is_file() for p in installed.rglob(rel.removeprefix("package:")))

        # a shipped mission, and a shipped map driven with the shipped model
        bodies = [{"mission": "l_turn_3mps", "timeout_s": 2.0, "realtime": False},
                  {"world": "building_31", "prediction": SHIPPED_MODEL, "v_max": 2.0, "timeout_s": 2.0,
                   "realtime": False}]
        ids = []
        for body in bodies:
            r = c.post("/api/trials", json=body, headers=AUTH)
            assert r.status_code == 201, r.text
            ids.append(r.json()["id"])
        for tid, body in zip(ids, bodies, strict=True):
            t = _wait(lambda tid=tid: (t := c.get(f"/api/trials/{tid}").json())["state"] == "done" and t, 120,
                      f"trial {tid} to finish")
            assert t["automatic_outcome"] not in (None, "error"), (body, t)
        assert c.get(f"/api/trials/{ids[1]}").json()["model"] == SHIPPED_MODEL
