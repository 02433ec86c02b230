"""Compile a C source of this package against the MuJoCo that Python loaded, once, and load it
with ctypes (timing/step.c, solvers/damped_solve.c).

The library is cached by the hash of its source, the MuJoCo version and the flags, in
`cache_dir()` (if that cannot be written, a folder in the temporary directory), written under
a temporary name and renamed, so that processes starting together (a sweep's workers) never
load a half-written file. Without a C compiler, MuJoCo's headers or a writable cache, `load`
returns None and says why in `reason`: the caller then runs its Python twin, which gives the
same numbers. RRC_NATIVE=0 in the environment makes `load` return None too.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

import mujoco

# -ffp-contract=off: no fused multiply-adds, so that the C arithmetic rounds as Python's does
FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off")
reason: dict[str, str] = {}  # source stem -> why it is not loaded
_loaded: dict[str, ctypes.CDLL | None] = {}


def cache_dir() -> Path:
    """$RRC_CACHE_DIR as given, else $XDG_CACHE_HOME/rrc, else ~/.cache/rrc, the last two only
    when absolute (the XDG rule; a user without a home would otherwise get a folder named '~'
    in the working directory), else a folder in the temporary directory."""
    if os.environ.get("RRC_CACHE_DIR"):
        return Path(os.environ["RRC_CACHE_DIR"])
    for base, sub in ((os.environ.get("XDG_CACHE_HOME"), "rrc"), (os.path.expanduser("~"), ".cache/rrc")):
        if base and Path(base).is_absolute():
            return Path(base) / sub
    return Path(tempfile.gettempdir()) / f"rrc-{os.getuid()}"


def _compiler() -> list[str] | None:
    """$CC if set (it alone), else the compiler Python was built with, else cc, else gcc:
    the first found on PATH."""
    if os.environ.get("CC"):
        cc = shlex.split(os.environ["CC"])
        return cc if cc and shutil.which(cc[0]) else None
    for cc in (shlex.split(sysconfig.get_config_var("CC") or ""), ["cc"], ["gcc"]):
        if cc and shutil.which(cc[0]):
            return cc
    return None


def _mujoco_library() -> Path | None:
    here = Path(mujoco.__file__).parent
    found = sorted(here.glob("libmujoco.so*")) + sorted(here.glob("libmujoco*.dylib"))
    return found[0] if found else None


def load(source: Path) -> ctypes.CDLL | None:
    """The compiled library of the C file `source`, or None (then `reason[source.stem]` says why)."""
    name = source.stem
    if os.environ.get("RRC_NATIVE", "1") == "0":
        reason[name] = "RRC_NATIVE=0"
        return None
    if name not in _loaded:
        _loaded[name] = _build(name, source)
    return _loaded[name]


def _build(name: str, source: Path) -> ctypes.CDLL | None:
    cc, lib = _compiler(), _mujoco_library()
    include = Path(mujoco.__file__).parent / "include"
    if not source.is_file():
        reason[name] = f"{source} not found"
        return None
    if cc is None:
        reason[name] = "no C compiler (set CC)"
        return None
    if lib is None or not (include / "mujoco" / "mujoco.h").exists():
        reason[name] = f"MuJoCo's library or headers not found in {include.parent}"
        return None
    key = hashlib.sha256(b"\0".join([source.read_bytes(), mujoco.__version__.encode(), " ".join(FLAGS).encode(),
                                     sys.platform.encode(), str(lib).encode()])).hexdigest()[:16]
    file = f"{name}-{key}.so"
    folders = (cache_dir(), Path(tempfile.gettempdir()) / f"rrc-{os.getuid()}")  # the cache, else /tmp
    for folder in folders:
        if (folder / file).exists():
            return _open(name, folder / file)
    for folder in folders:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}-", suffix=".so")
            os.close(fd)
        except OSError as exc:
            reason[name] = f"cache {folder} not writable: {exc}"
            continue
        cmd = [*cc, *FLAGS, "-I", str(include), str(source), "-o", tmp, str(lib), f"-Wl,-rpath,{lib.parent}"]
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
            failed = f"failed: {done.stderr.strip()[-400:]}" if done.returncode != 0 else ""
        except (OSError, subprocess.TimeoutExpired) as exc:
            failed = str(exc)
        if failed:
            reason[name] = f"{' '.join(cmd)} {failed}"
            Path(tmp).unlink(missing_ok=True)
            return None
        os.replace(tmp, folder / file)
        return _open(name, folder / file)
    return None


def _open(name: str, path: Path) -> ctypes.CDLL | None:
    try:
        return ctypes.CDLL(str(path))
    except OSError as exc:
        reason[name] = f"{path}: {exc}"
        return None
