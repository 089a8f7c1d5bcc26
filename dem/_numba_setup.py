"""Numba configuration, applied before any kernel is compiled.

Cache folder: Numba keys a cached kernel on its own source file only, so a kernel that
inlines a sub-law from another file (every contact loop does) would keep stale machine code
after that file changes.  The cache therefore lives in a folder named after a hash of all
kernel sources (dem/contact, dem/kernels): any edit gives a fresh folder.  A user's
NUMBA_CACHE_DIR is respected as the parent folder.

Threading: prefer Numba's OpenMP layer: a step starts several parallel loops, and OpenMP starts
one about a hundred times faster than TBB on a few cores.
"""
import hashlib
import os
from pathlib import Path

import numba

_HERE = Path(__file__).parent


def kernel_source_hash() -> str:
    h = hashlib.sha1()
    for folder in ("contact", "kernels"):
        for path in sorted((_HERE / folder).glob("*.py")):
            h.update(path.name.encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:12]


def configure():
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", str(Path.home() / ".cache")), "seedcal", "numba")
    numba.config.CACHE_DIR = os.path.join(base, kernel_source_hash())
    if "NUMBA_THREADING_LAYER" not in os.environ:
        numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]


configure()
