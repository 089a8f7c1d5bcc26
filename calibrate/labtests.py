"""The virtual lab tests a study can name, and the factory that builds one from settings.

:data:`LABTESTS` maps a name to its class, whose objects satisfy
:class:`dem.labtests.base.LabTest` (``name``, ``parameters``, ``responses``,
``response_units``, ``settings``, ``settings_table()``, ``run(params, seed) -> LabResult``; a
test registered from elsewhere needs ``name``, ``parameters`` and ``run`` at least).  Entries are imported on first use, so that reading a study or a CSV
does not load the DEM engine (Numba and its kernels); an entry whose module is missing (a
test registered from a package that is not installed) is named as not installed.

:func:`make_labtest` builds a test from two dicts:

- ``settings``: what the user typed (the study's ``labtest.settings`` and ``fidelity``),
  passed to the class's constructor, which validates them.  ``fidelity: full`` (a preset
  name) arrives as ``fidelity="full"``, ``fidelity: {density_scaling: 100}`` as the settings
  it holds; every test of :mod:`dem.labtests` has the presets "full" (and "reduced" where a
  cheaper variant means something).  A key with a unit suffix is
  converted to SI at this edge and passed without it (``drop_height_mm: 150`` ->
  ``drop_height=0.15``), see :data:`SETTING_UNITS`.  A key the constructor does not take is an
  error naming the keys it takes.
- ``context``: what the study knows about the material (:func:`material_context`): seed axes,
  volume distribution, wall material, under the standard keyword names of
  :data:`CONTEXT_KEYS`.  A lab test takes those it has constructor arguments for; the others
  are left out (a drop test has no use for a volume distribution).

``LabTestRef`` is the picklable recipe (name, settings, context) that worker processes turn
into a lab test again; it is also what a stage's fingerprint records of the lab test.
"""
from __future__ import annotations

import importlib
import importlib.util
import inspect
import json
import math
import sys
from collections.abc import MutableMapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from calibrate.errors import UserError

if TYPE_CHECKING:          # the DEM engine is imported on first use only
    from dem.labtests.base import LabTest

# name -> "module:Class"; modules are imported on first use only
_LOCATIONS: dict[str, str] = {
    "drop": "dem.labtests.drop:DropTest",
    "cylinder_lift": "dem.labtests.cylinder_lift:CylinderLift",
    "seed_box": "dem.labtests.seed_box:SeedBox",
    "compression": "dem.labtests.compression:CompressionTest",
}

# unit suffix of a setting key -> factor to SI; longest suffix wins (_mm3 before _mm)
SETTING_UNITS: dict[str, tuple[float, str]] = {
    "_mm3": (1e-9, "m^3"),
    "_mm_s": (1e-3, "m/s"),
    "_mm": (1e-3, "m"),
    "_mpa": (1e6, "Pa"),
    "_kg_m3": (1.0, "kg/m^3"),
    "_g": (1e-3, "kg"),
    "_ms": (1e-3, "s"),
}

# the standard names under which a study offers its material to a lab test's constructor
CONTEXT_KEYS: dict[str, str] = {
    "seed_length": "seed length L (m)",
    "seed_width": "seed width W (m)",
    "seed_thickness": "seed thickness T (m)",
    "seed_volume_mean": "mean seed volume (m^3)",
    "seed_volume_sd": "sd of the seed volume (m^3)",
    "volume_truncate": "the volume distribution is truncated at mean +/- this many sd",
    "wall_density": "density of the device material (kg/m^3)",
    "wall_shear_modulus": "shear modulus of the device material (Pa)",
    "wall_poisson": "Poisson's ratio of the device material (-)",
}


class LabTestRegistry(MutableMapping):
    """name -> lab-test class.  An entry is a class or a ``"package.module:Class"`` string,
    imported on first access, so a registered test whose module does not exist yet costs
    nothing until a study names it."""

    def __init__(self, entries: dict):
        self._entries = dict(entries)

    def __getitem__(self, name):
        entry = self._entries[name]
        if isinstance(entry, str):
            module_name, cls_name = entry.split(":")
            entry = getattr(importlib.import_module(module_name), cls_name)
            self._entries[name] = entry
        return entry

    def __setitem__(self, name, entry):
        self._entries[name] = entry

    def __delitem__(self, name):
        del self._entries[name]

    def __contains__(self, name):
        return name in self._entries        # registered, imported or not

    def __iter__(self):
        return iter(sorted(self._entries))

    def __len__(self):
        return len(self._entries)

    def module_of(self, name: str) -> str:
        entry = self._entries[name]
        return entry.split(":")[0] if isinstance(entry, str) else entry.__module__

    def available(self) -> list[str]:
        """Registered names whose module can be found now (sorted)."""
        out = []
        for name in self:
            entry = self._entries[name]
            if not isinstance(entry, str):
                out.append(name)
                continue
            try:
                if importlib.util.find_spec(entry.split(":")[0]) is not None:
                    out.append(name)
            except ImportError:
                pass
        return out


LABTESTS = LabTestRegistry(_LOCATIONS)


def labtest_class(name: str):
    """The class registered under ``name``; UserError naming the available tests if none."""
    if not isinstance(name, str) or name not in LABTESTS:
        raise UserError(f"unknown lab test {name!r}; available: {', '.join(LABTESTS.available())}")
    module = LABTESTS.module_of(name)
    try:
        return LABTESTS[name]
    except ModuleNotFoundError as exc:
        if exc.name is None or not (module == exc.name or module.startswith(exc.name + ".")):
            raise               # the test's module exists but one of its imports is broken
        raise UserError(f"lab test {name!r} is not installed in this version (module {module} "
                        f"is missing); available: {', '.join(LABTESTS.available())}") from None


class SettingError(UserError):
    """A lab-test setting that is wrong: ``key`` (as typed), ``detail``, ``allowed``."""

    def __init__(self, where: str, key: str, detail: str, allowed: str | None = None):
        self.key = key
        self.detail = detail
        self.allowed = allowed
        text = f"{where}.{key}: {detail}" if where else f"{key}: {detail}"
        super().__init__(text + (f"; allowed: {allowed}" if allowed else ""))


def constructor_keywords(cls) -> dict[str, object] | None:
    """The keyword arguments a lab-test class takes, with their defaults.  A constructor
    with ``**settings`` takes the keys of its module's (or class's) ``SETTINGS`` table too;
    None if it takes ``**kwargs`` without such a table (then anything is passed through)."""
    out = {}
    var_kw = False
    for p in list(inspect.signature(cls.__init__).parameters.values())[1:]:
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY):
            out[p.name] = None if p.default is p.empty else p.default
        elif p.kind == p.VAR_KEYWORD:
            var_kw = True
    if var_kw:
        table = getattr(cls, "SETTINGS", None)
        if table is None:
            table = getattr(sys.modules.get(cls.__module__), "SETTINGS", None)
        if not isinstance(table, dict):
            return None
        for k, spec in table.items():
            out.setdefault(k, getattr(spec, "default", spec))
    return out


def to_si_settings(settings: dict | None, where: str = "settings") -> dict:
    """Setting keys with a unit suffix converted to SI (see :data:`SETTING_UNITS`);
    :class:`SettingError` for a value that is not a number or a setting given twice."""
    if settings is None:
        return {}
    if not isinstance(settings, dict):
        raise UserError(f"{where}: expected a mapping of setting names to values, got "
                        f"{type(settings).__name__}")
    out: dict = {}
    origin: dict = {}
    for key, value in settings.items():
        if not isinstance(key, str) or not key:
            raise SettingError(where, str(key), "setting names must be text")
        name, factor = key, None
        for suffix in sorted(SETTING_UNITS, key=len, reverse=True):
            if key.endswith(suffix) and len(key) > len(suffix):
                name, factor = key[: -len(suffix)], SETTING_UNITS[suffix][0]
                break
        if factor is not None:
            unit = key[len(name) + 1:]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise SettingError(where, key, f"{value!r} is not a number",
                                   f"a number in {unit}")
            try:
                x = float(value)
            except OverflowError:
                x = math.inf
            if not math.isfinite(x):
                raise SettingError(where, key, f"{value!r} must be finite", f"a number in {unit}")
            value = x * factor
        if name in out:
            raise SettingError(where, key, f"{origin[name]!r} and {key!r} set the same setting "
                               f"{name!r}", "one of them")
        out[name] = value
        origin[name] = key
    return out


def make_labtest(name: str, settings: dict | None = None, context: dict | None = None) -> "LabTest":
    """Build lab test ``name`` from user ``settings`` (unit suffixes converted to SI) and the
    study's material ``context`` (only the keys its constructor takes are passed).

    Errors (an unknown name, a setting the test does not take, a value it refuses) are
    :class:`UserError` naming the setting and what is allowed.
    """
    cls = labtest_class(name)
    accepted = constructor_keywords(cls)
    user = to_si_settings(settings)
    if accepted is None:           # **kwargs and no table: the class checks every key itself
        accepted = dict.fromkeys(user)
    kwargs = {k: v for k, v in (context or {}).items() if k in accepted}
    unknown = sorted(set(user) - set(accepted))
    if unknown:
        typed = next((k for k in (settings or {}) if k == unknown[0]
                                         or k.startswith(unknown[0] + "_")), unknown[0])
        allowed = ", ".join(f"{k} (default {accepted[k]!r})" for k in sorted(accepted))
        raise SettingError("", typed, f"lab test {name!r} has no setting {unknown[0]!r}",
                           allowed + " (a length also as NAME_mm, a modulus as NAME_mpa)")
    kwargs.update(user)
    try:
        return cls(**kwargs)
    except UserError:
        raise
    except Exception as exc:   # DemInputError (a ValueError), or whatever the test raises
        text = str(exc) if isinstance(exc, ValueError) else f"{type(exc).__name__}: {exc}"
        raise UserError(f"lab test {name!r} refused its settings: {text}") from None


# settings of how a run is executed, not of what it simulates: left out of the plan's check
RUNTIME_SETTINGS = ("threads",)


@dataclass(frozen=True)
class LabTestRef:
    """A picklable, hashable recipe for a lab test: name and JSON of settings and context."""

    name: str
    settings_json: str = "{}"
    context_json: str = "{}"

    @classmethod
    def of(cls, name: str, settings: dict | None = None, context: dict | None = None) -> "LabTestRef":
        """The recipe; of ``context`` only the keys the test's constructor takes are kept
        (so a stage's fingerprint does not change with material data the test ignores)."""
        accepted = constructor_keywords(labtest_class(name))
        ctx = {k: v for k, v in (context or {}).items() if accepted is None or k in accepted}
        return cls(name, json.dumps(settings or {}, sort_keys=True, default=str),
                   json.dumps(ctx, sort_keys=True, default=str))

    @property
    def settings(self) -> dict:
        return json.loads(self.settings_json)

    @property
    def context(self) -> dict:
        return json.loads(self.context_json)

    def build(self) -> "LabTest":
        """The lab test object (see :func:`make_labtest`)."""
        return make_labtest(self.name, self.settings, self.context)

    def effective_settings(self) -> dict | None:
        """The settings the built test runs with, presets and defaults resolved (JSON values;
        ``threads`` left out: it does not say what is simulated), or None for a test that
        does not expose a ``settings`` dict.  Recorded in a stage's plan, so that a resumed
        study notices a default that changed in the code since its runs were made."""
        resolved = getattr(self.build(), "settings", None)
        if not isinstance(resolved, dict):
            return None
        kept = {k: v for k, v in resolved.items() if k not in RUNTIME_SETTINGS}
        return json.loads(json.dumps(kept, sort_keys=True, default=str))

    def describe(self) -> dict:
        return {"name": self.name, "settings": self.settings, "context": self.context,
                "effective_settings": self.effective_settings()}


class LabTestSuite:
    """Several lab tests a study runs at every design point, one after the other, as one
    lab test: its responses are theirs (names unique over the tests), ``run(params, seed)``
    gives each test the parameters it takes and the run's seed, and merges the results.

    A study that calibrates against two lab tests (Study A's drop and cylinder lift) needs
    both responses of every design point from one run record, so that the designs, the
    surrogates and NSGA-II see one table; the tests share no state (each builds its own
    simulation).  A run fails when one of its tests fails: the others' responses are kept
    to look at, as a single test keeps its own.
    """

    def __init__(self, tests):
        self.tests = list(tests)
        if len(self.tests) < 2:
            raise UserError("a suite of lab tests needs two tests or more")
        self.name = "+".join(t.name for t in self.tests)
        params: list[str] = []
        responses: list[str] = []
        for t in self.tests:
            params += [p for p in getattr(t, "parameters", ()) if p not in params]
            for r in getattr(t, "responses", ()):
                if r in responses:
                    raise UserError(f"lab tests {self.name}: response {r!r} is given by two tests")
                responses.append(r)
        self.parameters = tuple(params)
        self.responses = tuple(responses)
        self.response_units = {k: v for t in self.tests
                               for k, v in (getattr(t, "response_units", None) or {}).items()}
        self.settings = {t.name: dict(getattr(t, "settings", None) or {}) for t in self.tests}

    def __repr__(self):
        return f"LabTestSuite({', '.join(repr(t) for t in self.tests)})"

    def settings_table(self) -> list[tuple]:
        return [(f"{t.name}.{row[0]}", *row[1:]) for t in self.tests
                for row in (t.settings_table() if hasattr(t, "settings_table") else [])]

    def run(self, params: dict | None = None, seed: int = 0):
        from dem.labtests.base import LabResult

        params = dict(params or {})
        unknown = sorted(set(params) - set(self.parameters))
        if unknown:
            raise UserError(f"lab tests {self.name} do not take parameter {unknown[0]!r}; they "
                            f"take: {', '.join(self.parameters)}")
        out = LabResult(responses={})
        failures = []
        for t in self.tests:
            taken = set(getattr(t, "parameters", ()))
            result = t.run({k: v for k, v in params.items() if k in taken}, seed)
            out.responses.update(getattr(result, "responses", None) or {})
            out.images.update(getattr(result, "images", None) or {})
            # the tests' arrays and facts share names (positions, steps): keep them apart
            for attr in ("snapshot", "curves", "info"):
                for k, v in (getattr(result, attr, None) or {}).items():
                    getattr(out, attr)[f"{t.name}.{k}"] = v
            why = str(getattr(result, "failure", "") or "")
            if why:
                failures.append(f"{t.name}: {why}")
        out.failure = "; ".join(failures)
        return out


@dataclass(frozen=True)
class LabTestSuiteRef:
    """The picklable recipe of a :class:`LabTestSuite`: one :class:`LabTestRef` per test."""

    parts: tuple

    @property
    def name(self) -> str:
        return "+".join(p.name for p in self.parts)

    def build(self) -> LabTestSuite:
        return LabTestSuite([p.build() for p in self.parts])

    def effective_settings(self) -> dict | None:
        return {p.name: p.effective_settings() for p in self.parts}

    def describe(self) -> dict:
        return {"name": self.name, "suite": [p.describe() for p in self.parts]}
