"""The conventions every ``prednav`` command keeps (stack/cli.py): help text, ``-v``, ``--home``, ``--json``."""

from __future__ import annotations

import argparse
import json
import logging
import subprocess
import sys
from pathlib import Path

import pytest

from stack.cli import _build_parser, log_level

# Commands that read or write the data dir (models, datasets, logs, the trial history) take --home.
HOME_COMMANDS = {"adapt", "calibrate-predictor", "collect", "eval-predictor", "experiment", "finetune",
                 "log export", "models", "predictor-report", "serve", "train", "trial"}


def _leaves(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()) -> dict[str, argparse.ArgumentParser]:
    """Every runnable command ("trial", "world render", ...) -> its parser."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        return {" ".join(prefix): parser}
    out: dict[str, argparse.ArgumentParser] = {}
    for action in subs:
        for name, child in action.choices.items():
            out.update(_leaves(child, (*prefix, name)))
    return out


LEAVES = _leaves(_build_parser())
ALL = sorted({" ".join(name.split()[:i]) for name in LEAVES for i in range(1, len(name.split()) + 1)})


def _run(*argv: str, home: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "stack.cli", *argv], capture_output=True, text=True,
                          timeout=300, check=False, cwd=home)


def test_the_known_commands_are_all_there() -> None:
    assert {"trial", "experiment", "serve", "bench", "collect", "world render", "log export"} <= set(LEAVES)


@pytest.mark.parametrize("command", ALL)
def test_help_exits_0_without_escapes_and_documents_every_option(command: str) -> None:
    result = _run(*command.split(), "--help")
    assert result.returncode == 0, result.stderr
    assert "%%" not in result.stdout and "%(" not in result.stdout
    if command in LEAVES:
        for action in LEAVES[command]._actions:
            if isinstance(action, argparse._HelpAction | argparse._SubParsersAction):
                continue
            name = "/".join(action.option_strings) or action.dest
            assert action.help and action.help != argparse.SUPPRESS and action.help.strip(), \
                f"prednav {command}: {name} has no help text"


def test_experiment_help_prints_a_single_percent_sign() -> None:
    out = _run("experiment", "--help").stdout
    assert "95% Wilson" in " ".join(out.split())


@pytest.mark.parametrize("argv, verbose", [(["world", "list"], 0), (["-v", "world", "list"], 1),
                                           (["world", "list", "-v"], 1), (["world", "list", "-vv"], 2),
                                           (["-v", "trial", "--world", "l_turn:0"], 1)])
def test_verbose_before_or_after_the_command(argv: list[str], verbose: int) -> None:
    assert _build_parser().parse_args(argv).verbose == verbose


def test_log_levels_quiet_by_default_info_for_the_server() -> None:
    assert [log_level(v) for v in (0, 1, 2)] == [logging.WARNING, logging.INFO, logging.DEBUG]
    assert log_level(0, quiet=False) == logging.INFO
    assert _build_parser().parse_args(["serve"]).quiet is False


@pytest.mark.parametrize("command", sorted(LEAVES))
def test_home_is_on_exactly_the_data_dir_commands(command: str) -> None:
    has_home = any("--home" in a.option_strings for a in LEAVES[command]._actions)
    assert has_home == (command in HOME_COMMANDS)


def test_a_command_without_a_data_dir_refuses_home() -> None:
    result = _run("world", "list", "--home", "/tmp/x")
    assert result.returncode == 2 and "unrecognized arguments: --home" in result.stderr


@pytest.mark.parametrize("command", sorted(c for c, p in LEAVES.items()
                                           if any("--json" in a.option_strings for a in p._actions)))
def test_json_is_a_flag_never_a_file(command: str) -> None:
    (action,) = [a for a in LEAVES[command]._actions if "--json" in a.option_strings]
    # a flag; bench's optional FILE is the deprecated spelling of --out FILE
    assert action.nargs == 0 or (command == "bench" and action.nargs == "?" and action.const is True)


@pytest.mark.parametrize("argv", [("world", "list", "--json"), ("bench", "--list", "--json"), ("models", "--json")])
def test_json_prints_exactly_one_document(argv: tuple[str, ...], tmp_path: Path) -> None:
    home_args = ("--home", str(tmp_path)) if argv[0] == "models" else ()
    result = _run(*argv, *home_args)
    assert result.returncode == 0, result.stderr
    json.loads(result.stdout)  # the whole of stdout is one JSON document


def test_bench_json_file_still_writes_the_file(tmp_path: Path) -> None:
    out = tmp_path / "b.json"
    result = _run("bench", "--stages", "physics_step", "--repeats", "5", "--json", str(out))
    assert result.returncode == 0, result.stderr
    assert "deprecated" in result.stderr
    assert json.loads(out.read_text())["stages"]["physics_step"]["n"] == 5
    assert json.loads(result.stdout) == json.loads(out.read_text())


def test_a_successful_trial_is_quiet_and_its_json_says_what_ran(tmp_path: Path) -> None:
    """l_turn:10000 at budget latencies has failed DT solves (INFO): without -v they stay off stderr."""
    argv = ("trial", "--world", "l_turn:10000", "--seed", "0", "--latency", "budget", "--json", "--home", str(tmp_path))
    quiet = _run(*argv)
    assert quiet.returncode == 0, quiet.stderr
    doc = json.loads(quiet.stdout)
    assert doc["outcome"] == "success"
    assert {"world": "l_turn:10000", "seed": 0, "mission": None, "overrides": {}}.items() <= doc.items()
    assert doc["model"] == "none" and doc["code_version"]
    assert "INFO" not in quiet.stderr and "DT solve failed" not in quiet.stderr, quiet.stderr
    loud = _run("-v", *argv)
    assert "INFO stack.control.transcription: DT solve failed" in loud.stderr  # the lines -v brings back
    assert json.loads(loud.stdout)["outcome"] == "success"  # stdout stays one JSON document
