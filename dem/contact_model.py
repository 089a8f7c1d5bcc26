"""Composition of contact laws from named slots, one compiled kernel per combination of law
functions (names that differ only in a run-time setting share one: the type-A rolling levers,
which the kernels read from the interaction table).

``ContactModel(normal="hertz", tangential="history", rolling="constant_torque")`` names one
sub-law per slot (see :data:`dem.contact.SLOTS`).  :meth:`ContactModel.kernels` returns the
module of compiled step kernels for that combination: the template
``dem/kernels/contact_loops.py`` with its three ``# slot:`` import lines replaced, written to
a cache folder and imported, so that Numba compiles and caches it like any other module.
Generating source is the only way we found to get per-combination kernels that Numba can
cache on disk: closures and function arguments are recompiled in every new process.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from dem._numba_setup import kernel_source_hash
from dem.contact import ROLLING_LEVER_KINDS, ROLLING_NEEDS_HISTORY, SLOTS
from dem.errors import DemInputError

_TEMPLATE = Path(__file__).parent / "kernels" / "contact_loops.py"
_SLOT_LINE = re.compile(r"^from (\S+) import (\w+) as (\w+)_law  # slot: (\w+)$", re.M)
_LOADED: dict[tuple[str, str, str], object] = {}


def kernel_cache_dir() -> Path:
    """Folder for generated kernel modules ($SEEDCAL_KERNEL_DIR, else ~/.cache/seedcal),
    one sub-folder per version of the kernel sources (see dem._numba_setup)."""
    base = os.environ.get("SEEDCAL_KERNEL_DIR")
    if not base:
        base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "seedcal" / "kernels"
    return Path(base) / kernel_source_hash()


@dataclass(frozen=True)
class ContactModel:
    """Names of the sub-law in each slot of the contact law."""

    normal: str = "hertz"
    tangential: str = "history"
    rolling: str = "constant_torque"

    def __post_init__(self):
        for slot in ("normal", "tangential", "rolling"):
            name = getattr(self, slot)
            valid = SLOTS[slot][1]
            if name not in valid:
                raise DemInputError(
                    f"unknown {slot} contact law {name!r}; valid {slot} laws: "
                    + ", ".join(sorted(valid)))

    @property
    def needs_rolling_history(self) -> bool:
        return ROLLING_NEEDS_HISTORY[self.rolling]

    @property
    def rolling_lever_kind(self) -> float:
        """The lever this model's rolling law takes (dem.contact.rolling's LEVER_*, for
        constant_torque_lever; LEVER_NONE for the others).  The kernels read it from the
        interaction table, so the variants that differ in it share one compiled kernel."""
        return ROLLING_LEVER_KINDS[self.rolling]

    def _functions(self) -> tuple[str, str, str]:
        """The law function of each slot: names that differ only in a run-time setting (the
        levers of type A's variants) share it, and with it one compiled kernel."""
        return tuple(SLOTS[slot][1][getattr(self, slot)] for slot in ("normal", "tangential",
                                                                      "rolling"))

    def __str__(self) -> str:
        return f"normal={self.normal} tangential={self.tangential} rolling={self.rolling}"

    def _source(self) -> tuple[str, str]:
        """(module name, source) of this combination's generated kernel module."""
        src = _TEMPLATE.read_text()

        fn = dict(zip(("normal", "tangential", "rolling"), self._functions()))

        def slot_import(m):
            slot = m.group(4)
            return f"from {SLOTS[slot][0]} import {fn[slot]} as {slot}_law  # slot: {slot}"

        new_src, count = _SLOT_LINE.subn(slot_import, src)
        if count != 3:
            raise RuntimeError(f"{_TEMPLATE} must hold exactly three '# slot:' import lines")
        digest = hashlib.sha1(new_src.encode()).hexdigest()[:10]
        return f"seedcal_step_{'_'.join(fn.values())}_{digest}", new_src

    def compiled(self) -> bool:
        """Whether Numba's on-disk cache holds this combination's step kernel (a process
        that runs it then loads it in a fraction of a second instead of compiling for
        minutes)."""
        import numba

        name, _ = self._source()
        root = Path(numba.config.CACHE_DIR)
        return root.is_dir() and any(root.rglob(f"{name}.advance-*.nbi"))

    def kernels(self):
        """The compiled step kernels (a module) for this combination."""
        key = self._functions()
        if key in _LOADED:
            return _LOADED[key]
        name, new_src = self._source()
        folder = kernel_cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}.py"
        if not path.exists() or path.read_text() != new_src:
            tmp = path.with_suffix(f".tmp{os.getpid()}")
            tmp.write_text(new_src)
            os.replace(tmp, path)      # atomic: parallel workers never see half a file
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        _LOADED[key] = module
        return module
