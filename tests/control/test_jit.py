"""The DT's NLP compiled to C (TranscriptionConfig.compile = "cached", control/jit_cc.py): the same
answers as CasADi's virtual machine, compiled once per machine and then taken from the cache, and
an uncompiled DT, not a failure, where no compiler works."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from control_fields import disc_field

from stack.control import DirectTranscription, TranscriptionProblem, jit_cc
from stack.core import ConfigError, State
from stack.core.config import TranscriptionConfig

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc on this machine: nothing to compile with")


def _problem() -> TranscriptionProblem:
    return TranscriptionProblem(State(0.0, 0.0, 2.0, 0.0, 0.0), State(5.0, 0.0, 2.0, 0.0, 0.0),
                                disc_field((2.5, 0.1)), v_max=3.0)


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_compiled_solves_as_the_virtual_machine_does_and_is_compiled_once(
        solver: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PREDNAV_JIT_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    plain = DirectTranscription(TranscriptionConfig(solver=solver, compile="off"))
    compiled = DirectTranscription(TranscriptionConfig(solver=solver, compile="cached"))
    assert not plain.compiled and compiled.compiled
    a, b = plain.solve(_problem()), compiled.solve(_problem())
    assert a.ok and b.ok and a.iterations == b.iterations
    np.testing.assert_allclose(b.trajectory.states, a.trajectory.states, atol=1e-7)
    objects = {p: p.stat().st_mtime_ns for p in (tmp_path / "cache").glob("*.o")}
    assert objects, "nothing was cached"
    again = DirectTranscription(TranscriptionConfig(solver=solver, compile="cached"))
    assert again.compiled
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "cache").glob("*.o")} == objects  # taken, not rebuilt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]  # no generated source left in the cwd


@pytest.mark.parametrize("cc", ["/nonexistent/cc", "false"])
def test_without_a_working_compiler_the_dt_runs_uncompiled(
        cc: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PREDNAV_JIT_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", cc)
    monkeypatch.chdir(tmp_path)
    dt = DirectTranscription(TranscriptionConfig(compile="cached"))
    assert not dt.compiled
    assert dt.solve(_problem()).ok


def test_the_front_end_compiles_a_source_once_and_then_copies_its_object(tmp_path: Path) -> None:
    calls = tmp_path / "calls"
    cc = tmp_path / "cc"  # gcc, counting its calls
    cc.write_text(f"#!/bin/sh\necho called >> {calls}\nexec gcc \"$@\"\n")
    cc.chmod(0o755)
    src = tmp_path / "f.c"
    src.write_text("int prednav_f(void) { return 42; }\n")
    cache = tmp_path / "cache"
    first, second = tmp_path / "a.o", tmp_path / "b.o"

    def compile_to(out: Path) -> int:
        return jit_cc.main([str(cache), str(cc), "-O0", "-fPIC", "-c", str(src), "-o", str(out)])

    assert compile_to(first) == 0 and first.is_file() and len(list(cache.glob("*.o"))) == 1
    assert compile_to(second) == 0 and second.read_bytes() == first.read_bytes()
    assert calls.read_text().count("called") == 1  # the second was a copy
    src.write_text("int prednav_f(void) { return 43; }\n")  # another source: compiled anew
    assert compile_to(second) == 0 and len(list(cache.glob("*.o"))) == 2
    assert calls.read_text().count("called") == 2
    assert jit_cc.main([str(cache), str(cc), str(first), "-o", str(tmp_path / "x.so"), "-shared"]) == 0  # links
    assert calls.read_text().count("called") == 3


def test_the_front_end_runs_as_a_script(tmp_path: Path) -> None:
    import subprocess

    src = tmp_path / "g.c"
    src.write_text("int prednav_g(void) { return 1; }\n")
    out = subprocess.run([sys.executable, jit_cc.__file__, str(tmp_path / "cache"), "gcc", "-fPIC", "-c", str(src),
                          "-o", str(tmp_path / "g.o")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "g.o").is_file()
    usage = subprocess.run([sys.executable, jit_cc.__file__], capture_output=True, text=True)
    assert usage.returncode == 2 and "usage" in usage.stderr


@pytest.mark.parametrize(("kw", "message"), [({"compile": "always"}, "compile must be"),
                                             ({"compile_flags": ("O2",)}, "compile_flags")])
def test_bad_compile_settings_are_refused(kw: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        TranscriptionConfig(**kw)  # type: ignore[arg-type]
