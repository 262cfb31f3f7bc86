"""A C compiler front end that remembers what it compiled: CasADi's shell JIT calls it to compile the
DT's NLP functions (control/transcription.py, ``TranscriptionConfig.compile``).

CasADi generates the same C source for the same NLP in every process and compiles it again each
time (``-fPIC -c SRC.c -o OBJ.o``, then ``OBJ.o -o LIB.so -shared``). Here a compile step whose
source, compiler and flags were seen before copies the object from the cache instead; the link
step (milliseconds) always runs. Run as a script, never imported by the stack, so it starts in
tens of milliseconds:

    python jit_cc.py CACHE_DIR CC ARGS...

Cache entries are written to a temporary name and renamed into place, so processes compiling at
once (two experiment workers) never read half an object.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path

VERSION = "1"  # bump to orphan every cached object


def _key(cc: str, args: list[str], src: Path) -> str:
    """The cache key: this front end's version, the compiler, its flags (paths left out) and the source."""
    h = hashlib.sha256(f"{VERSION}\0{cc}\0".encode())
    skip = {str(src)}
    if "-o" in args:
        skip.add(args[args.index("-o") + 1])
    h.update("\0".join(a for a in args if a not in skip).encode())
    h.update(b"\0")
    h.update(src.read_bytes())
    return h.hexdigest()


def main(argv: list[str]) -> int:
    if len(argv) < 3:
        sys.stderr.write("usage: jit_cc.py CACHE_DIR CC ARGS...\n")
        return 2
    cache, cc, args = Path(argv[0]), argv[1], argv[2:]
    sources = [a for a in args if a.endswith(".c")]
    if "-c" not in args or "-o" not in args or len(sources) != 1:  # the link step, or not ours: just run it
        return subprocess.call([cc, *args])
    src, out = Path(sources[0]), Path(args[args.index("-o") + 1])
    hit = cache / f"{_key(cc, args, src)}.o"
    if hit.is_file():
        out.write_bytes(hit.read_bytes())
        return 0
    rc = subprocess.call([cc, *args])
    if rc == 0:
        try:
            cache.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=cache, suffix=".tmp")
            with os.fdopen(fd, "wb") as f:
                f.write(out.read_bytes())
            os.replace(tmp, hit)
        except OSError as exc:  # a read-only or full cache: compiled all the same, remembered next time
            sys.stderr.write(f"jit_cc: could not cache {hit}: {exc}\n")
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
