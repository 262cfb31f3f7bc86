"""The README's commands are true: every `prednav` line in its bash blocks parses with the real
argument parser, and the cheap ones run as written (from the repository root)."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from stack.cli import _build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PLACEHOLDER = re.compile(r"\.\.\.|<[^>]+>|\bFILE\b|\bHOST:PORT\b|\bMODEL\b|\bDIR\b")
# run for real: cheap and side-effect free apart from files under the temp dir
CHEAP = ("world pairs", "world render", "trial --mission")


def _commands() -> list[str]:
    blocks = re.findall(r"```bash\n(.*?)```", README.read_text(), flags=re.S)
    out = []
    for block in blocks:
        for line in block.splitlines():
            cmd = line.split("  #")[0].strip()
            if cmd.startswith(".venv/bin/prednav "):
                cmd = cmd[len(".venv/bin/"):]
            if cmd.startswith("prednav ") and "&&" not in cmd:
                out.append(cmd)
    return out


COMMANDS = _commands()


def test_the_readme_has_its_commands() -> None:
    assert len(COMMANDS) >= 8
    text = README.read_text()
    assert "bash scripts/setup.sh && .venv/bin/prednav serve" in text and "bash scripts/test.sh" in text
    assert len(text.splitlines()) <= 200


@pytest.mark.parametrize("cmd", COMMANDS)
def test_every_command_parses(cmd: str) -> None:
    if PLACEHOLDER.search(cmd):
        print(f"skipped parsing (placeholders stand for the user's values): {cmd}")
        return
    args = shlex.split(cmd)[1:]
    _build_parser().parse_args(args)  # SystemExit(2) on an unknown command or a bad option


@pytest.mark.parametrize("cmd", [c for c in COMMANDS if c.removeprefix("prednav ").startswith(CHEAP)])
def test_cheap_commands_run(cmd: str, tmp_path: Path) -> None:
    args = shlex.split(cmd)[1:]
    args = [str(tmp_path / Path(a).name) if a.endswith(".png") else a for a in args]
    if args[0] == "trial":
        args += ["--home", str(tmp_path / "home")]
    done = subprocess.run([sys.executable, "-m", "stack.cli", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip()
