"""Compiling a C kernel with the machine's C compiler on first use, cached under ~/.cache/stt-fleet
(or the temp dir) by the hash of its source, its headers, the flags and the target they resolve to;
loaded with ctypes. No build step at install: without a compiler `KernelUnavailable` says why and
the caller runs the Python path.

The kernels reproduce the Python reference bit for bit (the tests check it), on whatever CPU builds
them, so that two hosts of one fleet fly identical lockstep rows. IEEE arithmetic is exact per
operation and per vector lane; what breaks it is fusing a multiply and an add into one rounding.
`-ffp-contract=off` is not enough for that: GCC 12's SLP vectorizer still forms fused add-sub
patterns (a vfmsubadd132pd in setpoint_fit.h's Euler rates, 1 ulp off Python's; GCC's RISC-V
vectorizer does the same, erincatto/box2d#1086), and `-mno-fma` does not remove the AVX-512
encodings of the same instructions (EVEX vfmsub132sd, vfmsubadd231pd at -march=x86-64-v4). So on
x86 the target is left with no fused instruction at all (no FMA, FMA4 or AVX-512); elsewhere the
vectorizer is off. tests/unit/test_native_isa.py compiles every kernel at each x86-64 level and
asserts no fused instruction outside `exact_fma`, the one deliberate use (pyfloat.h).

STT_FLEET_MARCH chooses the -march (default `native`); CI runs the bit-identity tests again at
x86-64-v2.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import platform
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

MARCH_ENV = "STT_FLEET_MARCH"
INCLUDE_DIR = Path(__file__).resolve().parent     # the headers both sides' kernels share
_X86 = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686")
_NO_FUSING = ["-mno-fma", "-mno-fma4", "-mno-avx512f"] if _X86 else ["-fno-tree-vectorize"]


def march() -> str:
    """The -march the kernels are built for: $STT_FLEET_MARCH, else `native`."""
    value = os.environ.get(MARCH_ENV, "").strip() or "native"
    if not re.fullmatch(r"[A-Za-z0-9._+-]+", value):
        raise KernelUnavailable(f"{MARCH_ENV}={value!r} is not a -march value")
    return value


def flags(arch: str | None = None) -> list[str]:
    """The compiler flags for -march=`arch` (default `march()`)."""
    return ["-O3", f"-march={arch or march()}", "-fno-fast-math", "-ffp-contract=off", *_NO_FUSING,
            f"-I{INCLUDE_DIR}"]


class KernelUnavailable(RuntimeError):
    pass


def cache_dir() -> Path:
    """Where built kernels (and the test suite's own venvs) are kept: $XDG_CACHE_HOME/stt-fleet,
    ~/.cache/stt-fleet, or a directory of this user's in the temp dir when neither can be written."""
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
    """The headers `source` includes with quotes, and theirs in turn (each once), in a fixed order:
    each looked up beside the file that includes it, then in INCLUDE_DIR, as the compiler does."""
    seen: dict[Path, None] = {}
    todo = [source]
    while todo:
        f = todo.pop(0)
        for h in re.findall(rb'^#include "([^"]+)"', f.read_bytes(), re.M):
            here = f.parent / h.decode()
            path = (here if here.exists() else INCLUDE_DIR / h.decode()).resolve()
            if path not in seen:
                seen[path] = None
                todo.append(path)
    return list(seen)


def compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise KernelUnavailable("no C compiler (cc, gcc) on PATH")
    return cc


@functools.lru_cache(maxsize=None)
def resolved_target(cc: str, cflags: tuple[str, ...]) -> str:
    """What `cflags` mean on this host: the compiler proper's command line as the driver
    expands it (`-march=native` becomes the CPU's name and every -m feature it has), so a cache
    shared by two hosts (a $HOME on NFS) never hands one a library built for the other's CPU."""
    r = subprocess.run([cc, *cflags, "-###", "-E", "-x", "c", os.devnull],
                       capture_output=True, text=True)
    if r.returncode != 0:
        detail = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit {r.returncode}"
        raise KernelUnavailable(f"{cc} failed: {detail} (resolving {' '.join(cflags)})")
    lines = [ln for ln in r.stderr.splitlines() if re.search(r"\bcc1\b", ln)]    # gcc's cc1, clang's -cc1
    # the -dumpbase and input parts name this call, not the target
    return re.sub(r'"?-dumpbase"? \S+|\S*/dev/null|"?-quiet"?', "", lines[-1] if lines else r.stderr).strip()


def build(source: Path) -> Path:
    """The shared library for `source`, compiled now unless the cache has it (the cache key covers
    the headers it includes with quotes, theirs too, so editing one rebuilds, and the target the
    flags resolve to on this host)."""
    if not source.exists():
        raise KernelUnavailable(f"{source} is missing")
    cc = compiler()
    cflags = flags()
    text = source.read_bytes()
    digest = hashlib.sha256(b"".join([text] + [h.read_bytes() for h in _headers(source)]) +
                            " ".join([cc] + cflags).encode() +
                            resolved_target(cc, tuple(cflags)).encode()).hexdigest()[:16]
    out = cache_dir() / f"{source.stem}-{digest}.so"
    if out.exists():
        return out
    tmp = out.with_suffix(f".{os.getpid()}.tmp")
    cmd = [cc, *cflags, "-shared", "-fPIC", "-o", str(tmp), str(source), "-lm"]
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


def unavailable_reason(source: Path) -> str | None:
    """None when the kernel `source` builds and loads here, else why not (one line)."""
    try:
        load(source)
        return None
    except (KernelUnavailable, OSError) as exc:
        return str(exc)


def load(source: Path) -> ctypes.CDLL:
    """The library for `source`, built and loaded once per process."""
    if source not in _LIBS:
        _LIBS[source] = ctypes.CDLL(str(build(source)))
    return _LIBS[source]


# -- binding a kernel's functions ----------------------------------------------------------------

PTR = ctypes.c_void_p          # any pointer argument: the bindings pass ready c_void_p references
CHECK_CALLS = False            # the test suite sets it: every bound call then converts by its argtypes


def bind(lib: ctypes.CDLL, name: str, signatures: dict, checked: bool = False):
    """lib's function `name` with its C prototype from `signatures` ({name: (restype, argtypes)}, the
    binding module's one declaration, held against the C source by
    tests/unit/flightlink/test_native_signatures.py). The restype is always set; the argtypes when
    `checked` (a call made once, or with Python numbers) or CHECK_CALLS: on the per-step calls
    ctypes converting argtypes costs ~2.2 us a call against ~0.8 us without, so they pass ready
    ctypes pointers and numbers, which the suite, checking every call, holds to the prototype."""
    restype, argtypes = signatures[name]
    fn = getattr(lib, name)
    fn.restype = restype
    if checked or CHECK_CALLS:
        fn.argtypes = argtypes
    return fn
