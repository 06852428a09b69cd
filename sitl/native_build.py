"""Compiling a C kernel with the machine's C compiler on first use, cached by the hash of its
source and flags under ~/.cache/stt-fleet (or the temp dir); loaded with ctypes. No build step at
install: without a compiler `KernelUnavailable` says why and the caller runs the Python path.

Kernels are built with -O3 -march=native but strict IEEE arithmetic (no -ffast-math, no fused
multiply-add), so they reproduce the Python reference bit for bit (the tests check it).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

# -ffp-contract=off is not enough: GCC 12's SLP vectorizer still fuses (a vfmsubadd132pd in
# setpoint_fit.h's Euler rates, 1 ulp off Python's; GCC's RISC-V vectorizer does the same,
# erincatto/box2d#1086). On x86 the FMA instructions are turned off; elsewhere the vectorizer.
_NO_FUSING = ["-mno-fma"] if platform.machine().lower() in ("x86_64", "amd64", "i386", "i686") else \
    ["-fno-tree-vectorize"]
FLAGS = ["-O3", "-march=native", "-fno-fast-math", "-ffp-contract=off", *_NO_FUSING]


class KernelUnavailable(RuntimeError):
    pass


def _cache_dir() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    try:
        d = base / "stt-fleet"
        d.mkdir(parents=True, exist_ok=True)
        return d
    except OSError:
        d = Path(tempfile.gettempdir()) / f"stt-fleet-{os.getuid()}"
        d.mkdir(parents=True, exist_ok=True)
        return d


def _headers(source: Path) -> list[Path]:
    """The headers `source` includes with quotes, and theirs in turn (each once), in a fixed order."""
    seen: dict[Path, None] = {}
    todo = [source]
    while todo:
        f = todo.pop(0)
        for h in re.findall(rb'^#include "([^"]+)"', f.read_bytes(), re.M):
            path = (f.parent / h.decode()).resolve()
            if path not in seen:
                seen[path] = None
                todo.append(path)
    return list(seen)


def build(source: Path) -> Path:
    """The shared library for `source`, compiled now unless the cache has it (the cache key covers
    the headers it includes with quotes, theirs too, so editing one rebuilds)."""
    if not source.exists():
        raise KernelUnavailable(f"{source} is missing")
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise KernelUnavailable("no C compiler (cc, gcc) on PATH")
    text = source.read_bytes()
    digest = hashlib.sha256(b"".join([text] + [h.read_bytes() for h in _headers(source)]) +
                            " ".join([cc] + FLAGS).encode()).hexdigest()[:16]
    out = _cache_dir() / f"{source.stem}-{digest}.so"
    if out.exists():
        return out
    tmp = out.with_suffix(f".{os.getpid()}.tmp")
    cmd = [cc, *FLAGS, "-shared", "-fPIC", "-o", str(tmp), str(source), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise KernelUnavailable(f"{cc} failed: {r.stderr.strip().splitlines()[-1] if r.stderr else r.returncode}")
    tmp.replace(out)        # atomic: processes building at once each install a whole library
    return out


_LIBS: dict = {}


def available(source: Path) -> bool:
    """Whether the kernel `source` builds and loads here (else its callers run the Python path)."""
    try:
        load(source)
        return True
    except (KernelUnavailable, OSError):
        return False


def load(source: Path) -> ctypes.CDLL:
    """The library for `source`, built and loaded once per process."""
    if source not in _LIBS:
        _LIBS[source] = ctypes.CDLL(str(build(source)))
    return _LIBS[source]
