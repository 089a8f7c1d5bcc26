"""Study files: one YAML file names a whole calibration; loaded into dataclasses, validated.

A study names the material, the device walls, the lab test and its settings, the lab
measurements, the parameters to calibrate (with units and ranges), the fixed parameters, and
the stages: screening (Plackett-Burman), steepest ascent, response surface (Box-Behnken or
central composite), surrogate, optimisation (NSGA-II) and verification.  Any stage can be
left out (or ``skip: true``), given explicitly (a response surface on named factors without
screening), or take its responses from a CSV file (``data:``) instead of DEM runs.

Units.  Keys carry the unit users type, as the output of ``calibrate lab`` does
(``length_mm``, ``volume_mm3``, ``density_kg_m3``, ``shear_modulus_mpa``; none for ratios).
A parameter states its ``unit`` (from :data:`UNITS`, which must suit the lab-test parameter
it maps to: MPa for a modulus, mm for a length), and its ``low``/``high`` are in that unit; a
fixed dimensional parameter is written with its unit (``"0.6 mm"`` or ``{value: 0.6, unit:
mm}``).  Everything is converted to SI here; designs and CSV files stay in the units typed.

Errors.  An unknown key, a wrong unit, a value out of range, a wrong type or a missing field
raises :class:`StudyError` (a :class:`~calibrate.errors.UserError`) whose message names the
file, the line, the key path (``stages.response_surface.alpha``) and what is allowed.

The schema, annotated: ``docs/study-files.md`` (``calibrate check FILE`` validates a file
and prints a summary).

Runs of a stage: :func:`stage_design` builds a stage's design table (parameters in the units
typed); :func:`expand_runs` turns it into :class:`RunSpec` s (design rows x replicates), each
with SI lab-test parameters, a seed derived from the master seed, the stage name, the design
row and the replicate (numpy SeedSequence), and a key that hashes (stage, parameters,
replicate, seed).
"""
from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from calibrate.errors import UserError

__all__ = [
    "StudyError", "Study", "SeedMaterial", "VolumeDistribution", "WallMaterial", "LabTestSpec",
    "Measurement", "Parameter", "FixedParameter", "DataSource", "ScreeningStage",
    "SteepestAscentStage", "ResponseSurfaceStage", "SurrogateStage", "Objective",
    "OptimisationStage", "VerificationStage", "AdaptiveStage", "RunnerConfig", "Stages", "RunSpec", "UNITS",
    "STAGE_ORDER", "DESIGN_STAGES", "load_study", "loads_study", "stage_design", "expand_runs",
    "derive_seed", "run_key", "plan_document", "load_stage_data", "summarize", "design_problems",
]

STAGE_ORDER = ("screening", "steepest_ascent", "response_surface", "adaptive", "surrogate",
               "optimisation", "verification")
# stages whose design points are lab-test runs (or rows of a data file); the adaptive stage's
# points are chosen while it runs
DESIGN_STAGES = ("screening", "steepest_ascent", "response_surface", "verification", "adaptive")

# SI unit of a lab-test parameter -> the units a user may type for it, with the factor to SI
UNITS: dict[str, dict[str, float]] = {
    "-": {"-": 1.0},
    "Pa": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9},
    "m": {"m": 1.0, "mm": 1e-3, "um": 1e-6},
    "kg/m^3": {"kg/m^3": 1.0, "g/cm^3": 1e3},
    "N/m^3": {"N/m^3": 1.0, "kN/m^3": 1e3, "MN/m^3": 1e6, "GN/m^3": 1e9, "N/mm^3": 1e9},
    "deg": {"deg": 1.0, "rad": 180.0 / math.pi},
    "s": {"s": 1.0, "ms": 1e-3},
    "N": {"N": 1.0, "kN": 1e3},
}
_ALL_UNITS = {u: si for si, table in UNITS.items() for u in table}
_ALL_FACTORS = {u: f for table in UNITS.values() for u, f in table.items()}

# physically allowed SI range of each lab-test parameter: (low, high, low open, high open)
_PHYSICAL = {
    "restitution": (0.0, 1.0, True, False),
    "friction": (0.0, math.inf, False, True),
    "rolling_friction": (0.0, math.inf, False, True),
    "seed_shear_modulus": (0.0, math.inf, True, True),
    "seed_poisson": (0.0, 0.5, False, True),
    "seed_density": (0.0, math.inf, True, True),
    "bond_formation_distance": (0.0, math.inf, False, True),
    "bond_": (0.0, math.inf, True, True),
}

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_MAX_SEED = 2 ** 63 - 1


def _physical_range(lab_name: str):
    for prefix in ("rolling_friction", "restitution", "friction"):
        if lab_name.startswith(prefix):
            return _PHYSICAL[prefix]
    if lab_name in _PHYSICAL:
        return _PHYSICAL[lab_name]
    if lab_name.startswith("bond_"):
        return _PHYSICAL["bond_"]
    return (-math.inf, math.inf, True, True)


def _range_text(lo, hi, lo_open, hi_open, unit="") -> str:
    u = f" {unit}" if unit and unit != "-" else ""
    if math.isinf(hi):
        return f"{'>' if lo_open else '>='} {lo:g}{u}"
    if math.isinf(lo):
        return f"{'<' if hi_open else '<='} {hi:g}{u}"
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}{u}"


# ======================================================================================
# errors and the reader that knows where each key is


class StudyError(UserError):
    """A problem in a study file: names the file, the line, the key path and what is allowed."""

    def __init__(self, file, key: str, message: str, allowed: str | None = None,
                 line: int | None = None):
        self.file = str(file)
        self.key = key
        self.detail = message
        self.allowed = allowed
        self.line = line
        where = f"file {self.file}"
        if line is not None:
            where += f", line {line}"
        if key:
            where += f", key {key}"
        text = f"{where}: {message}"
        if allowed:
            text += f"; allowed: {allowed}"
        super().__init__(text)


def _join(path: str, key) -> str:
    if isinstance(key, int) and not isinstance(key, bool):
        return f"{path}[{key}]"
    key = str(key)
    if not re.fullmatch(r"[\w\-+]+", key):     # a key with spaces, dots, newlines...: quoted
        return f"{path}[{key!r}]"
    return f"{path}.{key}" if path else key


def _node_lines(root) -> tuple[dict[str, int], list[tuple[str, int, int]]]:
    """Key path -> 1-based line of every node of a composed YAML tree, and the keys that
    appear twice in one mapping (PyYAML keeps the last one silently)."""
    import yaml

    lines: dict[str, int] = {}
    dups: list[tuple[str, int, int]] = []
    stack = [("", root)]
    while stack:
        path, node = stack.pop()
        if node is None:
            continue
        lines.setdefault(path, node.start_mark.line + 1)
        if isinstance(node, yaml.MappingNode):
            seen: dict[str, int] = {}
            for knode, vnode in node.value:
                if not isinstance(knode, yaml.ScalarNode):
                    continue
                key = knode.value
                sub = _join(path, key)
                if key in seen and key != "<<":
                    dups.append((sub, seen[key], knode.start_mark.line + 1))
                seen[key] = knode.start_mark.line + 1
                lines[sub] = knode.start_mark.line + 1
                stack.append((sub, vnode))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                stack.append((_join(path, i), item))
    return lines, dups


class _Reader:
    """Typed access to the parsed YAML with errors that carry file, line and key path."""

    def __init__(self, file, lines: dict[str, int]):
        self.file = file
        self.lines = lines

    def error(self, path: str, message: str, allowed: str | None = None) -> StudyError:
        line = None
        p = path
        while True:
            if p in self.lines:
                line = self.lines[p]
                break
            if not p:
                break
            p = p.rsplit(".", 1)[0] if "." in p.rsplit("]", 1)[-1] else re.sub(r"\[\d+\]$", "", p)
            if p == path:
                break
        return StudyError(self.file, path, message, allowed, line)

    # -------------------------------------------------------------- containers
    def mapping(self, path, value, keys: dict[str, str], required=(), what="a mapping") -> dict:
        if value is None:
            value = {}
        if not isinstance(value, dict):
            raise self.error(path, f"expected {what}, got {_kind(value)}",
                             "keys " + ", ".join(keys))
        for k in value:
            if not isinstance(k, str):
                raise self.error(path, f"key {k!r} is not a name", "keys " + ", ".join(keys))
        unknown = [k for k in value if k not in keys]
        if unknown:
            k = unknown[0]
            hint = difflib.get_close_matches(k, list(keys), n=1, cutoff=0.6)
            unit_hint = _unit_hint(k, keys)
            msg = f"unknown key {k!r}"
            if unit_hint:
                msg += f" ({unit_hint})"
            elif hint:
                msg += f" (did you mean {hint[0]!r}?)"
            raise self.error(_join(path, k), msg, "keys " + ", ".join(keys))
        missing = [k for k in required if k not in value]
        if missing:
            raise self.error(path, f"missing key {missing[0]!r}",
                             "required keys " + ", ".join(required))
        return value

    def sequence(self, path, value, what="a list") -> list:
        if not isinstance(value, list):
            raise self.error(path, f"expected {what}, got {_kind(value)}", what)
        return value

    # -------------------------------------------------------------- scalars
    def number(self, path, value, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False,
               unit="", what="a number") -> float:
        x = _to_float(value)
        allowed = _range_text(lo, hi, lo_open, hi_open, unit)
        if x is None:
            raise self.error(path, f"{_show(value)} is not {what}", allowed)
        if not math.isfinite(x):
            raise self.error(path, f"{_show(value)} must be finite", allowed)
        if (x <= lo if lo_open else x < lo) or (x >= hi if hi_open else x > hi):
            raise self.error(path, f"{_show(value)} is out of range", allowed)
        return x

    def integer(self, path, value, lo=None, hi=None) -> int:
        x = _to_float(value)
        lo_t = -math.inf if lo is None else lo
        hi_t = math.inf if hi is None or hi >= 2 ** 62 else hi
        allowed = "a whole number " + _range_text(lo_t, hi_t, False, False)
        if isinstance(value, int) and not isinstance(value, bool):
            n = value
        elif x is not None and math.isfinite(x) and float(x).is_integer() and abs(x) < 2 ** 63:
            n = int(x)
        else:
            raise self.error(path, f"{_show(value)} is not a whole number", allowed)
        if (lo is not None and n < lo) or (hi is not None and n > hi):
            raise self.error(path, f"{n} is out of range", allowed)
        return n

    def text(self, path, value, choices=None, what="text") -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.error(path, f"{_show(value)} is not {what}",
                             ", ".join(choices) if choices else None)
        value = value.strip()
        if choices is not None and value not in choices:
            hint = difflib.get_close_matches(value, list(choices), n=1, cutoff=0.6)
            msg = f"{value!r} is not allowed" + (f" (did you mean {hint[0]!r}?)" if hint else "")
            raise self.error(path, msg, ", ".join(choices))
        return value

    def boolean(self, path, value) -> bool:
        if not isinstance(value, bool):
            raise self.error(path, f"{_show(value)} is not true or false", "true, false")
        return value

    def name_list(self, path, value, choices, what="names", allow_word: str | None = None):
        """A list of names from ``choices`` (or the single word ``allow_word``)."""
        if allow_word is not None and value == allow_word:
            return allow_word
        allowed = (f"{allow_word} or " if allow_word else "") + "a list of " + ", ".join(choices)
        if isinstance(value, str):
            value = [v.strip() for v in value.split(",")] if "," in value else [value]
        if not isinstance(value, list) or not value:
            raise self.error(path, f"expected a list of {what}, got {_show(value)}", allowed)
        out = []
        for i, v in enumerate(value):
            if not isinstance(v, str) or v not in choices:
                raise self.error(_join(path, i), f"{_show(v)} is not one of the {what}", allowed)
            if v in out:
                raise self.error(_join(path, i), f"{v!r} is named twice", allowed)
            out.append(v)
        return tuple(out)


def _kind(value) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"{value!r} (true/false)"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, str):
        return f"text {_show(value)}"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    return f"{type(value).__name__} {_show(value)}"


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _to_float(value) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        try:
            return float(value)
        except OverflowError:
            return math.inf
    if isinstance(value, str):
        # PyYAML reads 4e6 (no dot) as text: take it as the number users meant
        s = value.strip()
        if not re.fullmatch(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?", s):
            return None
        try:
            return float(s)
        except (ValueError, OverflowError):
            return None
    return None


_UNIT_STEMS = {"length": "mm", "width": "mm", "thickness": "mm", "volume": "mm3",
               "density": "kg_m3", "model_density": "kg_m3", "shear_modulus": "mpa",
               "drop_height": "mm"}


def _unit_hint(key: str, keys) -> str | None:
    """For ``shear_modulus_gpa`` when ``shear_modulus_mpa`` is allowed: say the unit."""
    for k in keys:
        for stem, unit in _UNIT_STEMS.items():
            if k == f"{stem}_{unit}" and key.startswith(stem) and key != k:
                rest = key[len(stem):].lstrip("_")
                if rest and not rest.startswith(("density", "modulus")):
                    return f"{stem.replace('_', ' ')} is typed in {unit.replace('_', '/')}: key {k}"
    return None


# ======================================================================================
# the dataclasses


@dataclass(frozen=True)
class VolumeDistribution:
    """Normal seed-volume distribution: mean and sd (m^3), truncated at mean +/- truncate_sd sd."""

    mean: float
    sd: float
    truncate_sd: float = 3.0


@dataclass(frozen=True)
class SeedMaterial:
    """The granular material: axes (m), volume distribution, densities (kg/m^3), shear modulus
    (Pa), Poisson's ratio (-).  ``model_density`` is the DEM seed model's density when it
    differs from the measured one (void compensation of a multi-sphere model)."""

    name: str
    length: float | None = None
    width: float | None = None
    thickness: float | None = None
    volume: VolumeDistribution | None = None
    density: float | None = None
    model_density: float | None = None
    shear_modulus: float | None = None
    poisson: float | None = None

    @property
    def dem_density(self) -> float | None:
        """Density the DEM uses (kg/m^3): the model density if given, else the measured one."""
        return self.model_density if self.model_density is not None else self.density


@dataclass(frozen=True)
class WallMaterial:
    """A device material: density (kg/m^3), shear modulus (Pa), Poisson's ratio (-)."""

    name: str
    density: float
    shear_modulus: float
    poisson: float


@dataclass(frozen=True)
class LabTestSpec:
    """The lab test: registry name (None: every stage reads data), the wall material it is
    made of, the user's settings (as typed, unit suffixes included) and the responses used."""

    name: str | None
    wall: str | None
    settings: dict
    responses: tuple[str, ...]


@dataclass(frozen=True)
class Measurement:
    """A lab measurement of one response: mean, sd, number of repeats (response's unit)."""

    response: str
    mean: float
    sd: float
    n: int
    unit: str | None = None


@dataclass(frozen=True)
class Parameter:
    """A calibrated parameter.  low, high, hold in ``unit`` (as typed); ``si_factor`` converts
    them to the SI unit of the lab-test parameter ``maps_to`` (None: data-only study)."""

    name: str
    symbol: str
    unit: str
    low: float
    high: float
    maps_to: str | None
    si_factor: float
    hold: float
    description: str = ""

    def to_si(self, value: float) -> float:
        return float(value) * self.si_factor

    @property
    def range(self) -> tuple[float, float]:
        return (self.low, self.high)


@dataclass(frozen=True)
class FixedParameter:
    """A lab-test parameter held at one value: SI ``value``, and the text as typed."""

    name: str
    value: float
    typed: str


@dataclass(frozen=True)
class DataSource:
    """Responses from a CSV file instead of DEM runs; ``columns`` renames CSV columns to
    study names (parameter names or symbols, responses)."""

    path: Path
    columns: dict = field(default_factory=dict)


@dataclass(frozen=True)
class ScreeningStage:
    """Plackett-Burman screening: ``runs`` (12/20/24) on ``factors`` at their low/high; the
    unused columns are ``dummies`` dummy columns; factors with p < ``alpha`` are significant."""

    runs: int
    factors: tuple[str, ...]
    dummies: int
    alpha: float = 0.05
    replicates: int = 1
    data: DataSource | None = None
    name: str = "screening"


@dataclass(frozen=True)
class SteepestAscentStage:
    """Path of steepest ascent: ``factors`` (or "significant"), ``steps`` points; direction
    "screening" (from the screening model, ``key_step`` coded units per step for the largest
    effect) or a mapping name -> step per run (units typed) from ``start`` (default centre)."""

    factors: tuple[str, ...] | str
    steps: int
    direction: str | dict
    start: dict | None
    key_step: float
    response: str
    sense: str
    replicates: int = 1
    data: DataSource | None = None
    name: str = "steepest_ascent"


@dataclass(frozen=True)
class ResponseSurfaceStage:
    """Box-Behnken (bbd) or central composite (ccd, axial ``alpha``) design on ``factors`` (or
    "significant"), ``center`` centre points; ``ranges`` name -> (low, high) in units typed,
    or "steepest_ascent" (set from the path), or None (the parameters' ranges)."""

    design: str
    factors: tuple[str, ...] | str
    alpha: str | float | None
    center: int
    ranges: dict | str | None
    replicates: int = 1
    data: DataSource | None = None
    name: str = "response_surface"


@dataclass(frozen=True)
class SurrogateStage:
    """Surrogate fitted to the response-surface runs: ``kind`` quadratic | gp, ``model``
    full | reduced (backward elimination), for ``responses`` (default: all)."""

    kind: str
    model: str
    responses: tuple[str, ...]
    name: str = "surrogate"


@dataclass(frozen=True)
class Objective:
    """relative_error |y - target| / |target| * 100 % (target default: the measurement mean),
    or a response to minimize / maximize as it is."""

    response: str
    kind: str
    target: float | None = None


@dataclass(frozen=True)
class OptimisationStage:
    """NSGA-II on the surrogates: objectives, population, generations, seed, the compromise
    rule (minimax | utopia | knee | weights), bounds name -> (low, high) in units typed."""

    objectives: tuple[Objective, ...]
    population: int
    generations: int
    seed: int
    compromise: str
    weights: dict | None
    bounds: dict | None
    allow_extrapolation: bool = False
    on_unreachable: str = "stop"
    extend: dict | None = None      # on_unreachable: extend -> limits, steps, step, center
    name: str = "optimisation"


@dataclass(frozen=True)
class VerificationStage:
    """DEM re-runs at the chosen point(s): ``replicates`` (new seeds), t-test ``test``
    (welch | one_sample) at ``alpha``; ``points`` Pareto points; ``params`` a given point."""

    replicates: int
    alpha: float
    test: str
    points: int
    params: dict | None
    responses: tuple[str, ...]
    data: DataSource | None = None
    tolerance_pct: float = 3.0
    name: str = "verification"


@dataclass(frozen=True)
class AdaptiveStage:
    """Gaussian processes choose the runs (:func:`calibrate.adaptive.calibrate_adaptive`):
    ``initial`` space-filling runs, then rounds of ``batch``, at most ``max_runs``, over
    ``factors`` in their low..high; the stop within ``tolerance_pct`` of every target."""

    factors: tuple[str, ...]
    initial: int | None
    batch: int
    max_runs: int
    tolerance_pct: float
    on_unreachable: str = "stop"
    ranges: dict | None = None       # factor -> (low, high), units typed; default low..high
    data: None = None
    replicates: int = 1
    name: str = "adaptive"


@dataclass(frozen=True)
class RunnerConfig:
    """Where runs go: ``workers`` local processes, or a Dask ``scheduler`` address;
    ``retries`` of a run whose worker was lost; Numba ``threads_per_worker``."""

    workers: int | None = None
    scheduler: str | None = None
    retries: int = 2
    threads_per_worker: int | None = None


@dataclass(frozen=True)
class Stages:
    """The stages of a study; a stage left out or skipped is None."""

    screening: ScreeningStage | None = None
    steepest_ascent: SteepestAscentStage | None = None
    response_surface: ResponseSurfaceStage | None = None
    adaptive: AdaptiveStage | None = None
    surrogate: SurrogateStage | None = None
    optimisation: OptimisationStage | None = None
    verification: VerificationStage | None = None

    def enabled(self) -> list[str]:
        return [s for s in STAGE_ORDER if getattr(self, s) is not None]


@dataclass(frozen=True)
class Study:
    """A loaded, validated study (see the module docstring for the file it comes from)."""

    path: Path
    name: str
    description: str
    seed: int
    output: Path
    replicates: int
    on_failure: str
    runner: RunnerConfig
    material: SeedMaterial | None
    walls: dict
    labtest: LabTestSpec
    fidelity: dict
    measurements: dict
    parameters: tuple[Parameter, ...]
    fixed: dict
    stages: Stages

    # ---------------------------------------------------------------- look-ups
    @property
    def responses(self) -> tuple[str, ...]:
        return self.labtest.responses

    def parameter(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name or p.symbol == name:
                return p
        raise UserError(f"study {self.path}: no parameter {name!r}; parameters: "
                        + ", ".join(p.name for p in self.parameters))

    def stage(self, name: str):
        if name not in STAGE_ORDER:
            raise UserError(f"unknown stage {name!r}; stages: {', '.join(STAGE_ORDER)}")
        return getattr(self.stages, name)

    def factor_ranges(self, names=None) -> dict[str, tuple[float, float]]:
        """name -> (low, high) in the units typed."""
        names = [p.name for p in self.parameters] if names is None else list(names)
        return {n: self.parameter(n).range for n in names}

    @property
    def runs_dem(self) -> bool:
        """True if some enabled stage needs lab-test runs."""
        for s in DESIGN_STAGES:
            st = getattr(self.stages, s)
            if st is not None and st.data is None:
                return True
        return False

    def stage_seed(self, stage: str) -> int:
        """A seed for a stage's own randomness (optimisation), derived from the master seed."""
        return derive_seed(self.seed, stage, 0, 0)

    # ---------------------------------------------------------------- lab test
    def material_context(self) -> dict:
        """The material as the standard constructor keywords of a lab test (SI)."""
        ctx = {}
        m = self.material
        if m is not None:
            for k in ("length", "width", "thickness"):
                if getattr(m, k) is not None:
                    ctx[f"seed_{k}"] = getattr(m, k)
            if m.volume is not None:
                ctx["seed_volume_mean"] = m.volume.mean
                ctx["seed_volume_sd"] = m.volume.sd
                ctx["volume_truncate"] = m.volume.truncate_sd
        wall = self.walls.get(self.labtest.wall) if self.labtest.wall else None
        if wall is not None:
            ctx["wall_density"] = wall.density
            ctx["wall_shear_modulus"] = wall.shear_modulus
            ctx["wall_poisson"] = wall.poisson
        return ctx

    def labtest_settings(self) -> dict:
        """The settings passed to the lab test: ``labtest.settings`` and ``fidelity``."""
        return {**self.labtest.settings, **self.fidelity}

    def labtest_ref(self):
        """The picklable recipe of the lab test (:class:`calibrate.labtests.LabTestRef`)."""
        from calibrate.labtests import LabTestRef

        if self.labtest.name is None:
            raise UserError(f"study {self.path}: no lab test named (key labtest.name); every "
                            "stage takes its responses from data")
        return LabTestRef.of(self.labtest.name, self.labtest_settings(), self.material_context())

    def base_params(self) -> dict[str, float]:
        """Lab-test parameters (SI) every run shares: material values the test takes, then
        the fixed parameters."""
        out: dict[str, float] = {}
        accepted = _labtest_parameters(self.labtest.name)
        m = self.material
        if m is not None:
            for lab, v in (("seed_density", m.dem_density), ("seed_shear_modulus", m.shear_modulus),
                           ("seed_poisson", m.poisson)):
                if v is not None and lab in accepted:
                    out[lab] = float(v)
        for f in self.fixed.values():
            out[f.name] = f.value
        return out

    def lab_params(self, values: dict) -> dict[str, float]:
        """SI lab-test parameters of one design point: ``values`` name -> value (units typed)
        for some parameters; the others at their ``hold`` value."""
        out = self.base_params()
        unknown = [k for k in values if k not in {p.name for p in self.parameters}]
        if unknown:
            raise UserError(f"study {self.path}: no parameter {unknown[0]!r}; parameters: "
                            + ", ".join(p.name for p in self.parameters))
        for p in self.parameters:
            if p.maps_to is None:
                continue
            out[p.maps_to] = p.to_si(values.get(p.name, p.hold))
        return out

    def to_dict(self) -> dict:
        """The study as plain data (JSON-ready)."""
        return json.loads(json.dumps(dataclasses.asdict(self), default=str))


def _labtest_parameters(name: str | None) -> tuple[str, ...]:
    if name is None:
        return ()
    from calibrate.labtests import labtest_class

    return tuple(getattr(labtest_class(name), "parameters", ()))


@dataclass(frozen=True)
class RunSpec:
    """One lab-test run of a stage: design ``row`` (0-based) and ``replicate`` (0-based),
    ``factors`` name -> value of every parameter (units typed), ``params`` the lab-test
    parameters (SI), ``seed`` and ``key`` (hash of stage, params, replicate, seed)."""

    stage: str
    row: int
    replicate: int
    seed: int
    params: dict
    factors: dict
    key: str
    responses: tuple = ()

    def label(self) -> str:
        return f"{self.stage} row {self.row + 1} rep {self.replicate + 1}"


# ======================================================================================
# loading


_TOP_KEYS = {
    "name": "study name (text)", "description": "free text", "seed": "master seed",
    "output": "results folder", "replicates": "runs per design point", "on_failure":
    "continue | stop", "runner": "workers or scheduler", "material": "the seed material",
    "walls": "device materials", "labtest": "the lab test", "fidelity": "lab-test settings",
    "measurements": "lab measurements", "parameters": "calibrated parameters",
    "fixed": "fixed lab-test parameters", "stages": "the stages",
}
_MATERIAL_KEYS = {"name": "", "length_mm": "", "width_mm": "", "thickness_mm": "",
                  "volume_mm3": "", "density_kg_m3": "", "model_density_kg_m3": "",
                  "shear_modulus_mpa": "", "poisson": ""}
_WALL_KEYS = {"density_kg_m3": "", "shear_modulus_mpa": "", "poisson": ""}
_LABTEST_KEYS = {"name": "", "wall": "", "settings": "", "responses": ""}
_MEAS_KEYS = {"mean": "", "sd": "", "n": "", "unit": ""}
_PARAM_KEYS = {"name": "", "symbol": "", "maps_to": "", "unit": "", "low": "", "high": "",
               "hold": "", "description": ""}
_RUNNER_KEYS = {"workers": "", "scheduler": "", "retries": "", "threads_per_worker": ""}
_STAGE_KEYS = {
    "screening": {"skip": "", "runs": "", "factors": "", "dummies": "", "alpha": "",
                  "replicates": "", "data": ""},
    "steepest_ascent": {"skip": "", "factors": "", "steps": "", "direction": "", "start": "",
                        "key_step": "", "response": "", "sense": "", "replicates": "",
                        "data": ""},
    "response_surface": {"skip": "", "design": "", "factors": "", "alpha": "", "center": "",
                         "ranges": "", "replicates": "", "data": ""},
    "adaptive": {"skip": "", "factors": "", "initial": "", "batch": "", "max_runs": "",
                 "tolerance_pct": "", "on_unreachable": "", "ranges": ""},
    "surrogate": {"skip": "", "kind": "", "model": "", "responses": ""},
    "optimisation": {"skip": "", "objectives": "", "population": "", "generations": "",
                     "seed": "", "compromise": "", "weights": "", "bounds": "",
                     "allow_extrapolation": "", "on_unreachable": "", "extend": ""},
    "verification": {"skip": "", "replicates": "", "alpha": "", "test": "", "points": "",
                     "params": "", "responses": "", "data": "", "tolerance_pct": ""},
}
PB_SIZES = (12, 20, 24)


def load_study(path) -> Study:
    """Read and validate a study file; :class:`StudyError` on any problem."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyError(path, "", "not found", "an existing study file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyError(path, "", f"cannot be read ({exc})", "a UTF-8 text file") from None
    return loads_study(text, path)


def loads_study(text: str, path="<string>") -> Study:
    """Validate a study given as YAML text; ``path`` names it in messages and anchors the
    relative paths of data files (its folder)."""
    import yaml

    path = Path(path)
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise StudyError(path, "", f"not valid YAML ({problem})", "YAML", line=line) from None
    except RecursionError:
        raise StudyError(path, "", "not valid YAML (nested too deeply)", "YAML") from None
    except Exception as exc:   # PyYAML lets a few constructor errors through (bad dates)
        raise StudyError(path, "", f"not valid YAML ({type(exc).__name__}: {exc})", "YAML") from None
    try:
        lines, dups = _node_lines(root)
    except RecursionError:
        raise StudyError(path, "", "not valid YAML (nested too deeply)", "YAML") from None
    rd = _Reader(path, lines)
    if dups:
        key, first, second = dups[0]
        raise StudyError(path, key, f"given twice (lines {first} and {second})",
                         "each key once", line=second)
    if doc is None:
        raise StudyError(path, "", "the file is empty", "a mapping with keys " + ", ".join(_TOP_KEYS))
    try:
        return _build(rd, doc, path)
    except RecursionError:
        raise StudyError(path, "", "nested too deeply", "a study mapping") from None


def _build(rd: _Reader, doc, path: Path) -> Study:
    top = rd.mapping("", doc, _TOP_KEYS, required=("seed",), what="a mapping of study keys")
    name = rd.text("name", top["name"]) if "name" in top else path.stem
    description = rd.text("description", top["description"]) if top.get("description") else ""
    seed = rd.integer("seed", top["seed"], 0, _MAX_SEED)
    output = Path(rd.text("output", top["output"], what="a folder name")) if "output" in top \
        else Path("results") / path.stem
    replicates = rd.integer("replicates", top.get("replicates", 1), 1, 1000)
    on_failure = rd.text("on_failure", top.get("on_failure", "continue"), ("continue", "stop"))
    runner = _runner(rd, top.get("runner"))
    material = _material(rd, top["material"]) if "material" in top else None
    walls = _walls(rd, top.get("walls"))
    labtest_raw = rd.mapping("labtest", top.get("labtest"), _LABTEST_KEYS)
    lab_name = None
    lab_cls = None
    if "name" in labtest_raw:
        from calibrate.labtests import LABTESTS, labtest_class

        lab_name = rd.text("labtest.name", labtest_raw["name"], list(LABTESTS))
        try:
            lab_cls = labtest_class(lab_name)
        except UserError as exc:
            raise rd.error("labtest.name", str(exc), ", ".join(LABTESTS.available())) from None
    wall = None
    if "wall" in labtest_raw:
        if not walls:
            raise rd.error("labtest.wall", "no walls are defined (key walls)",
                           "walls: {NAME: {density_kg_m3, shear_modulus_mpa, poisson}}")
        wall = rd.text("labtest.wall", labtest_raw["wall"], list(walls))
    elif len(walls) == 1:
        wall = next(iter(walls))
    elif len(walls) > 1 and lab_name is not None:
        raise rd.error("labtest", "missing key 'wall': several wall materials are defined",
                       ", ".join(walls))
    settings = rd.mapping("labtest.settings", labtest_raw.get("settings"),
                          _AnyKeys(), what="a mapping of settings")
    fidelity = top.get("fidelity")
    if isinstance(fidelity, str):        # a lab test's named preset: fidelity: reduced
        fidelity = {"fidelity": rd.text("fidelity", fidelity, what="a preset name")}
    fidelity = rd.mapping("fidelity", fidelity, _AnyKeys(),
                          what="a mapping of settings (or a preset name)")
    both = sorted(set(settings) & set(fidelity))
    if both:
        raise rd.error(f"fidelity.{both[0]}", f"{both[0]!r} is also in labtest.settings; give it once",
                       "each setting in labtest.settings or in fidelity")

    declared = tuple(getattr(lab_cls, "responses", ()) or ())
    if "responses" in labtest_raw:
        if declared:
            responses = rd.name_list("labtest.responses", labtest_raw["responses"], declared,
                                     f"responses of lab test {lab_name!r}")
        else:
            responses = _free_names(rd, "labtest.responses", labtest_raw["responses"])
    elif declared:
        responses = declared
    else:
        raise rd.error("labtest", "missing key 'responses'" + (
            f" (lab test {lab_name!r} does not declare its responses)" if lab_name else
            " (a study without a lab test names the responses of its data files)"),
            "a list of response names")
    measurements = _measurements(rd, top.get("measurements"), responses,
                                 getattr(lab_cls, "response_units", None) or {})
    accepted = tuple(getattr(lab_cls, "parameters", ())) if lab_cls is not None else None
    parameters = _parameters(rd, top.get("parameters"), accepted, responses)
    fixed = _fixed(rd, top.get("fixed"), accepted, parameters)
    if material is not None and accepted is not None:
        for lab, key, given in (("seed_density", "density_kg_m3", material.dem_density),
                                ("seed_shear_modulus", "shear_modulus_mpa", material.shear_modulus),
                                ("seed_poisson", "poisson", material.poisson)):
            if lab in fixed and lab in accepted and given is not None:
                raise rd.error(f"fixed.{lab}", f"{lab} is already given by material.{key} "
                               "(the material's value is used; a parameter may vary it)",
                               f"leave {lab} out of fixed")
    stages = _stages(rd, top.get("stages"), parameters, responses, measurements, replicates,
                     seed, path)
    study = Study(path=path, name=name, description=description, seed=seed, output=output,
                  replicates=replicates, on_failure=on_failure, runner=runner, material=material,
                  walls=walls, labtest=LabTestSpec(lab_name, wall, dict(settings), responses),
                  fidelity=dict(fidelity), measurements=measurements, parameters=parameters,
                  fixed=fixed, stages=stages)
    _check_coherence(rd, study)
    if lab_name is not None:
        _check_labtest_builds(rd, study, settings, fidelity)
    return study


class _AnyKeys(dict):
    """A key set that takes every name (lab-test settings are checked by the lab test)."""

    def __contains__(self, key):
        return True

    def __iter__(self):
        return iter(["any setting of the lab test"])


def _free_names(rd, path, value) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    seq = rd.sequence(path, value, "a list of names")
    out = []
    for i, v in enumerate(seq):
        if not isinstance(v, str) or not _NAME.match(v):
            raise rd.error(_join(path, i), f"{_show(v)} is not a name",
                           "letters, digits and _ , starting with a letter")
        if v in out:
            raise rd.error(_join(path, i), f"{v!r} is named twice", "each name once")
        out.append(v)
    if not out:
        raise rd.error(path, "the list is empty", "at least one name")
    return tuple(out)


def _runner(rd, raw) -> RunnerConfig:
    r = rd.mapping("runner", raw, _RUNNER_KEYS)
    if "workers" in r and "scheduler" in r:
        raise rd.error("runner", "give workers (local processes) or scheduler (a Dask cluster), "
                       "not both", "workers: N | scheduler: ADDRESS")
    workers = rd.integer("runner.workers", r["workers"], 1, 4096) if "workers" in r else None
    scheduler = None
    if "scheduler" in r:
        scheduler = rd.text("runner.scheduler", r["scheduler"], what="a scheduler address")
        if not re.fullmatch(r"([a-z]+://)?[\w.\-\[\]:]+(:\d+)?/?", scheduler):
            raise rd.error("runner.scheduler", f"{scheduler!r} is not an address",
                           "tcp://HOST:PORT (Dask scheduler)")
    retries = rd.integer("runner.retries", r.get("retries", 2), 0, 100)
    tpw = rd.integer("runner.threads_per_worker", r["threads_per_worker"], 1, 1024) \
        if "threads_per_worker" in r else None
    return RunnerConfig(workers, scheduler, retries, tpw)


def _measured(rd, path, value, lo, hi, lo_open, hi_open, unit, factor):
    """A number, or a ``{mean, sd, n}`` mapping (calibrate lab's output) read as its mean."""
    if isinstance(value, dict):
        rd.mapping(path, value, {"mean": "", "sd": "", "n": "", "ci95": "", "value": "",
                                 "distribution": "", "shapiro_w": "", "shapiro_p": "",
                                 "volume_of_mean_axes": "", "void_fraction": "", "method": ""})
        if "mean" in value:
            path, value = _join(path, "mean"), value["mean"]
        elif "value" in value:
            path, value = _join(path, "value"), value["value"]
        else:
            raise rd.error(path, "missing key 'mean'", "a number or {mean, sd, n}")
    return rd.number(path, value, lo, hi, lo_open, hi_open, unit) * factor


def _material(rd, raw) -> SeedMaterial:
    m = rd.mapping("material", raw, _MATERIAL_KEYS, required=("name",))
    name = rd.text("material.name", m["name"])
    length, width, thick = (
        _measured(rd, f"material.{k}", m[k], 0.0, 1000.0, True, False, "mm", 1e-3) if k in m else None
        for k in ("length_mm", "width_mm", "thickness_mm"))
    axes = [a for a in (length, width, thick) if a is not None]
    if axes and len(axes) != 3:
        missing = [k for k in ("length_mm", "width_mm", "thickness_mm") if k not in m]
        raise rd.error("material", f"missing key {missing[0]!r} (the seed's three axes go together)",
                       "length_mm, width_mm, thickness_mm")
    if axes and (width > length or thick > length):
        raise rd.error("material.length_mm", f"length {1e3 * length:g} mm must be the longest axis "
                       f"(width {1e3 * width:g} mm, thickness {1e3 * thick:g} mm)", "L >= W, T")
    volume = None
    if "volume_mm3" in m:
        v = rd.mapping("material.volume_mm3", m["volume_mm3"],
                       {"mean": "", "sd": "", "n": "", "truncate_sd": "", "distribution": "",
                        "shapiro_w": "", "shapiro_p": "", "volume_of_mean_axes": "", "ci95": ""},
                       required=("mean", "sd"))
        if "distribution" in v and v["distribution"] != "normal":
            raise rd.error("material.volume_mm3.distribution", f"{_show(v['distribution'])} is not "
                           "supported", "normal")
        mean = rd.number("material.volume_mm3.mean", v["mean"], 0.0, 1e9, True, False, "mm^3")
        sd = rd.number("material.volume_mm3.sd", v["sd"], 0.0, mean, False, True, "mm^3")
        k = rd.number("material.volume_mm3.truncate_sd", v.get("truncate_sd", 3.0), 0.0, 10.0,
                      True, False)
        if mean - k * sd <= 0:
            raise rd.error("material.volume_mm3.truncate_sd",
                           f"mean - {k:g} sd = {mean - k * sd:g} mm^3 leaves non-positive volumes",
                           f"< {mean / sd:g} (mean / sd)" if sd > 0 else "> 0")
        volume = VolumeDistribution(mean * 1e-9, sd * 1e-9, k)
    density = _measured(rd, "material.density_kg_m3", m["density_kg_m3"], 0.0, 1e5, True, False,
                        "kg/m^3", 1.0) if "density_kg_m3" in m else None
    model_density = _measured(rd, "material.model_density_kg_m3", m["model_density_kg_m3"], 0.0,
                              1e5, True, False, "kg/m^3", 1.0) if "model_density_kg_m3" in m else None
    shear = _measured(rd, "material.shear_modulus_mpa", m["shear_modulus_mpa"], 0.0, 1e7, True,
                      False, "MPa", 1e6) if "shear_modulus_mpa" in m else None
    poisson = _measured(rd, "material.poisson", m["poisson"], 0.0, 0.5, False, True, "", 1.0) \
        if "poisson" in m else None
    return SeedMaterial(name, length, width, thick, volume, density, model_density, shear, poisson)


def _walls(rd, raw) -> dict:
    w = rd.mapping("walls", raw, _AnyKeys(), what="a mapping of wall material names")
    out = {}
    for name, spec in w.items():
        path = f"walls.{name}"
        if not _NAME.match(name):
            raise rd.error(path, f"{name!r} is not a name", "letters, digits and _")
        s = rd.mapping(path, spec, _WALL_KEYS, required=tuple(_WALL_KEYS))
        out[name] = WallMaterial(
            name,
            rd.number(f"{path}.density_kg_m3", s["density_kg_m3"], 0.0, 1e5, True, False, "kg/m^3"),
            rd.number(f"{path}.shear_modulus_mpa", s["shear_modulus_mpa"], 0.0, 1e7, True, False,
                      "MPa") * 1e6,
            rd.number(f"{path}.poisson", s["poisson"], 0.0, 0.5, False, True))
    return out


def _measurements(rd, raw, responses, units) -> dict:
    ms = rd.mapping("measurements", raw, {r: "" for r in responses},
                    what="a mapping of response names to {mean, sd, n}")
    out = {}
    for resp, spec in ms.items():
        path = f"measurements.{resp}"
        s = rd.mapping(path, spec, _MEAS_KEYS, required=("mean", "sd", "n"))
        unit = None
        if "unit" in s:
            unit = rd.text(f"{path}.unit", s["unit"])
            if resp in units and unit != units[resp]:
                raise rd.error(f"{path}.unit", f"{unit!r} is not the unit the lab test reports "
                               f"{resp} in", units[resp])
        out[resp] = Measurement(
            resp, rd.number(f"{path}.mean", s["mean"]),
            rd.number(f"{path}.sd", s["sd"], 0.0), rd.integer(f"{path}.n", s["n"], 1), unit)
    return out


def _parameters(rd, raw, accepted, responses) -> tuple[Parameter, ...]:
    from dem.labtests.base import PARAMETERS

    if raw is None:
        raw = []
    seq = rd.sequence("parameters", raw, "a list of parameters")
    out: list[Parameter] = []
    seen_names: dict[str, int] = {}
    seen_lab: dict[str, int] = {}
    for i, item in enumerate(seq):
        path = f"parameters[{i}]"
        required = ("name", "low", "high") if accepted is None else ("name", "maps_to", "low", "high")
        p = rd.mapping(path, item, _PARAM_KEYS, required=required)
        name = rd.text(f"{path}.name", p["name"], what="a name")
        if not _NAME.match(name) or name.endswith("_coded"):
            raise rd.error(f"{path}.name", f"{name!r} is not a usable column name",
                           "letters, digits and _, starting with a letter, not ending in _coded")
        symbol = rd.text(f"{path}.symbol", p["symbol"]) if "symbol" in p else name
        if not _NAME.match(symbol):
            raise rd.error(f"{path}.symbol", f"{symbol!r} is not a usable column name",
                           "letters, digits and _, starting with a letter")
        for label, key in (("name", name), ("symbol", symbol)):
            if key in seen_names and not (label == "symbol" and key == name):
                raise rd.error(f"{path}.{label}", f"{key!r} is already used by parameters"
                               f"[{seen_names[key]}]", "unique names and symbols")
            if key in responses:
                raise rd.error(f"{path}.{label}", f"{key!r} is also a response name",
                               "names that are not responses")
        seen_names[name] = i
        seen_names.setdefault(symbol, i)
        maps_to = None
        si_unit = None
        if "maps_to" in p:
            choices = list(accepted) if accepted is not None else list(PARAMETERS)
            maps_to = rd.text(f"{path}.maps_to", p["maps_to"], choices)
            if maps_to in seen_lab:
                raise rd.error(f"{path}.maps_to", f"{maps_to!r} is already calibrated by "
                               f"parameters[{seen_lab[maps_to]}]", "each lab-test parameter once")
            seen_lab[maps_to] = i
            si_unit, table = _unit_table(maps_to)
        if si_unit is not None:
            if "unit" in p:
                unit = rd.text(f"{path}.unit", p["unit"], list(table), what="a unit")
            elif si_unit == "-":
                unit = "-"
            else:
                raise rd.error(path, f"missing key 'unit' ({maps_to} is in {si_unit})",
                               ", ".join(table))
            factor = table[unit]
        else:
            unit = rd.text(f"{path}.unit", p["unit"], list(_ALL_UNITS), what="a unit") \
                if "unit" in p else "-"
            factor = 1.0
        lo_phys, hi_phys, lo_open, hi_open = _physical_range(maps_to or "")
        if factor != 1.0 and not math.isinf(lo_phys):
            lo_phys /= factor
        if factor != 1.0 and not math.isinf(hi_phys):
            hi_phys /= factor
        low = rd.number(f"{path}.low", p["low"], lo_phys, hi_phys, lo_open, hi_open, unit)
        high = rd.number(f"{path}.high", p["high"], lo_phys, hi_phys, lo_open, hi_open, unit)
        if not high > low:
            raise rd.error(f"{path}.high", f"high ({high:g}) must exceed low ({low:g})",
                           f"> {low:g} {unit}".rstrip(" -"))
        hold = rd.number(f"{path}.hold", p["hold"], low, high, False, False, unit) if "hold" in p \
            else 0.5 * (low + high)
        desc = rd.text(f"{path}.description", p["description"]) if p.get("description") else ""
        out.append(Parameter(name, symbol, unit, low, high, maps_to, factor, hold, desc))
    return tuple(out)


def _unit_table(lab: str) -> tuple[str, dict[str, float]]:
    """SI unit of a lab-test parameter and the units a user may type for it.  A parameter
    that dem.labtests.base.PARAMETERS does not list (a test's own) may be typed in any unit
    of UNITS (converted to that unit's SI base) and must name it."""
    from dem.labtests.base import PARAMETERS

    if lab in PARAMETERS:
        si = PARAMETERS[lab][0]
        return si, UNITS.get(si, {si: 1.0})
    return "a unit the parameter table does not state", dict(_ALL_FACTORS)


def _fixed(rd, raw, accepted, parameters) -> dict:
    from dem.labtests.base import PARAMETERS

    choices = list(accepted) if accepted is not None else list(PARAMETERS)
    f = rd.mapping("fixed", raw, {c: "" for c in choices},
                   what="a mapping of lab-test parameter names to values")
    calibrated = {p.maps_to: i for i, p in enumerate(parameters) if p.maps_to}
    out = {}
    for lab, value in f.items():
        path = f"fixed.{lab}"
        if lab in calibrated:
            raise rd.error(path, f"{lab} is calibrated by parameters[{calibrated[lab]}]; a "
                           "parameter cannot be fixed too", "parameters not calibrated")
        si, table = _unit_table(lab)
        typed = value
        unit = None
        if isinstance(value, dict):
            rd.mapping(path, value, {"value": "", "unit": ""}, required=("value",))
            if "unit" in value:
                unit = rd.text(f"{path}.unit", value["unit"], list(table), what="a unit")
            typed, value = value, value["value"]
            vpath = f"{path}.value"
        elif isinstance(value, str) and _to_float(value) is None:
            parts = value.strip().split()
            if len(parts) != 2:
                raise rd.error(path, f"{_show(value)} is not a number with a unit",
                               f"e.g. '1.0 {next(iter(table))}' with a unit of " + ", ".join(table))
            value, unit = parts
            if unit not in table:
                raise rd.error(path, f"unit {unit!r} does not suit {lab} ({si})", ", ".join(table))
            vpath = path
        else:
            vpath = path
        if unit is None:
            if si != "-":
                raise rd.error(path, f"{lab} is in {si}: give the unit ('{_show(value)} "
                               f"{next(iter(table))}' or {{value: ..., unit: ...}})", ", ".join(table))
            unit = "-"
        factor = table[unit]
        lo, hi, lo_open, hi_open = _physical_range(lab)
        x = rd.number(vpath, value, lo / factor if not math.isinf(lo) else lo,
                      hi / factor if not math.isinf(hi) else hi, lo_open, hi_open, unit)
        out[lab] = FixedParameter(lab, x * factor, str(typed))
    return out


def _data_source(rd, path, raw, base: Path) -> DataSource | None:
    if raw is None:
        return None
    if isinstance(raw, str):
        spec = {"file": raw}
    else:
        spec = rd.mapping(path, raw, {"file": "", "columns": ""}, required=("file",),
                          what="a file name or {file, columns}")
    f = rd.text(f"{path}.file" if not isinstance(raw, str) else path, spec["file"],
                what="a file name")
    cols = rd.mapping(f"{path}.columns", spec.get("columns"), _AnyKeys(),
                      what="a mapping CSV column -> study name")
    for k, v in cols.items():
        if not isinstance(v, str) or not v:
            raise rd.error(f"{path}.columns.{k}", f"{_show(v)} is not a name",
                           "a parameter name or symbol, or a response")
    p = Path(f)
    if not p.is_absolute():
        p = base / p
    return DataSource(p, dict(cols))


def _stage_common(rd, name, raw, default_replicates):
    path = f"stages.{name}"
    s = rd.mapping(path, raw, _STAGE_KEYS[name])
    skip = rd.boolean(f"{path}.skip", s["skip"]) if "skip" in s else False
    reps = rd.integer(f"{path}.replicates", s["replicates"], 1, 1000) if "replicates" in s \
        else default_replicates
    return path, s, skip, reps


def _stages(rd, raw, parameters, responses, measurements, replicates, seed, file: Path) -> Stages:
    st = rd.mapping("stages", raw, _STAGE_KEYS, what="a mapping of stage names")
    names = [p.name for p in parameters]
    symbols = {p.symbol: p.name for p in parameters}
    base = file.parent
    out: dict = {}

    def factor_list(path, value, allow_significant):
        if isinstance(value, list):
            value = [symbols.get(v, v) if isinstance(v, str) else v for v in value]
        return rd.name_list(path, value, names, "parameters",
                            "significant" if allow_significant else None)

    def ranges_map(path, value, factors, allow_point=False):
        r = rd.mapping(path, value, {n: "" for n in names}, what="a mapping name -> [low, high]")
        res = {}
        for n, v in r.items():
            if allow_point and not isinstance(v, (list, dict, bool)):
                # one value: the factor is held there (optimisation bounds)
                p = next(q for q in parameters if q.name == n)
                x = rd.number(f"{path}.{n}", v, unit=p.unit)
                res[n] = (x, x)
                continue
            seq = v if isinstance(v, list) else None
            if seq is None or len(seq) != 2:
                raise rd.error(f"{path}.{n}", f"expected [low, high], got {_show(v)}", "[low, high]")
            p = next(q for q in parameters if q.name == n)
            lo = rd.number(f"{path}.{n}[0]", seq[0], unit=p.unit)
            hi = rd.number(f"{path}.{n}[1]", seq[1], unit=p.unit)
            if not hi > lo:
                raise rd.error(f"{path}.{n}", f"high ({hi:g}) must exceed low ({lo:g})", "low < high")
            res[n] = (lo, hi)
        return res

    # -------------------------------------------------------------- screening
    if "screening" in st:
        path, s, skip, reps = _stage_common(rd, "screening", st["screening"], replicates)
        if not skip:
            factors = factor_list(f"{path}.factors", s["factors"], False) if "factors" in s \
                else tuple(names)
            if len(factors) < 2:
                raise rd.error(f"{path}.factors" if "factors" in s else "parameters",
                               f"screening needs at least 2 factors, got {len(factors)}",
                               "2 to 23 parameters")
            if "runs" in s:
                runs = rd.integer(f"{path}.runs", s["runs"])
                if runs not in PB_SIZES:
                    raise rd.error(f"{path}.runs", f"{runs} is not a Plackett-Burman size",
                                   ", ".join(map(str, PB_SIZES)))
                if runs - 1 < len(factors):
                    raise rd.error(f"{path}.runs", f"a {runs}-run Plackett-Burman screens at most "
                                   f"{runs - 1} factors, not {len(factors)}",
                                   ", ".join(str(r) for r in PB_SIZES if r - 1 >= len(factors)) or "none")
            else:
                fits = [r for r in PB_SIZES if r - 1 >= len(factors)]
                if not fits:
                    raise rd.error(f"{path}.factors", f"{len(factors)} factors are more than a "
                                   f"{PB_SIZES[-1]}-run Plackett-Burman screens", "at most 23")
                runs = fits[0]
            dummies = runs - 1 - len(factors)
            if "dummies" in s:
                d = rd.integer(f"{path}.dummies", s["dummies"], 0)
                if d != dummies:
                    raise rd.error(f"{path}.dummies", f"{d} dummy columns do not match: a {runs}-run "
                                   f"design on {len(factors)} factors leaves {dummies}", str(dummies))
            alpha = rd.number(f"{path}.alpha", s.get("alpha", 0.05), 0.0, 1.0, True, True)
            data = _data_source(rd, f"{path}.data", s.get("data"), base)
            out["screening"] = ScreeningStage(runs, factors, dummies, alpha, reps, data)
    screening_on = "screening" in out

    # -------------------------------------------------------------- steepest ascent
    if "steepest_ascent" in st:
        path, s, skip, reps = _stage_common(rd, "steepest_ascent", st["steepest_ascent"], replicates)
        if not skip:
            if "factors" in s:
                factors = factor_list(f"{path}.factors", s["factors"], True)
            else:
                factors = "significant" if screening_on else tuple(names)
            if factors == "significant" and not screening_on:
                raise rd.error(f"{path}.factors", "'significant' needs the screening stage, which "
                               "is skipped", "a list of parameter names")
            direction = s.get("direction", "screening" if screening_on else None)
            dpath = f"{path}.direction"
            if direction is None:
                raise rd.error(path, "missing key 'direction' (no screening stage to take it from)",
                               "screening, or a mapping name -> step per run")
            if isinstance(direction, str):
                direction = rd.text(dpath, direction, ("screening",))
                if not screening_on:
                    raise rd.error(dpath, "'screening' needs the screening stage, which is skipped",
                                   "a mapping name -> step per run")
            else:
                d = rd.mapping(dpath, direction, {n: "" for n in names},
                               what="'screening' or a mapping name -> step per run")
                if not d:
                    raise rd.error(dpath, "the mapping is empty", "name -> step per run")
                direction = {n: rd.number(f"{dpath}.{n}", v, unit=next(
                    q.unit for q in parameters if q.name == n)) for n, v in d.items()}
                if all(v == 0 for v in direction.values()):
                    raise rd.error(dpath, "every step is zero", "a non-zero step")
                if "factors" in s and (factors == "significant" or set(factors) != set(direction)):
                    raise rd.error(dpath, "a given direction names its own factors: it must give a "
                                   "step for each of stages.steepest_ascent.factors and no other "
                                   "(or leave factors out)",
                                   ", ".join(factors) if factors != "significant" else "leave factors out")
                factors = tuple(direction)
            start = None
            if "start" in s:
                if not isinstance(direction, dict):
                    raise rd.error(f"{path}.start", "a start point goes with a given direction; a "
                                   "screening direction starts at the design centre",
                                   "leave start out")
                sm = rd.mapping(f"{path}.start", s["start"], {n: "" for n in direction})
                start = {n: rd.number(f"{path}.start.{n}", v) for n, v in sm.items()}
            steps = rd.integer(f"{path}.steps", s.get("steps", 5), 2, 100)
            key_step = rd.number(f"{path}.key_step", s.get("key_step", 1.0), 0.0, 10.0, True, False,
                                 "coded")
            if "response" in s:
                response = rd.text(f"{path}.response", s["response"], list(responses))
            elif len(responses) == 1:
                response = responses[0]
            else:
                raise rd.error(path, "missing key 'response' (the study has several)",
                               ", ".join(responses))
            sense = rd.text(f"{path}.sense", s.get("sense", "toward_target"),
                            ("toward_target", "ascent", "descent"))
            if sense == "toward_target" and response not in measurements:
                raise rd.error(f"{path}.sense", f"toward_target needs a measurement of {response!r} "
                               "(key measurements)", "ascent, descent")
            data = _data_source(rd, f"{path}.data", s.get("data"), base)
            out["steepest_ascent"] = SteepestAscentStage(factors, steps, direction, start, key_step,
                                                         response, sense, reps, data)

    # -------------------------------------------------------------- response surface
    if "response_surface" in st:
        path, s, skip, reps = _stage_common(rd, "response_surface", st["response_surface"], replicates)
        if not skip:
            design = rd.text(f"{path}.design", s.get("design"), ("bbd", "ccd")) if "design" in s \
                else None
            if design is None:
                raise rd.error(path, "missing key 'design'", "bbd, ccd")
            if "factors" in s:
                factors = factor_list(f"{path}.factors", s["factors"], True)
            elif screening_on:
                factors = "significant"
            else:
                factors = tuple(names)
            if factors == "significant" and not screening_on:
                raise rd.error(f"{path}.factors", "'significant' needs the screening stage, which "
                               "is skipped", "a list of parameter names")
            if factors != "significant":
                need = 3 if design == "bbd" else 2
                if len(factors) < need:
                    raise rd.error(f"{path}.factors" if "factors" in s else "parameters",
                                   f"a {design} design needs at least {need} factors, got "
                                   f"{len(factors)}", f"{need} or more parameters")
            alpha = None
            if "alpha" in s:
                if design != "ccd":
                    raise rd.error(f"{path}.alpha", "alpha is the axial distance of a central "
                                   "composite design (design: ccd)", "leave alpha out for bbd")
                a = s["alpha"]
                if isinstance(a, str) and _to_float(a) is None:
                    alpha = rd.text(f"{path}.alpha", a, ("rotatable", "face", "inscribed"))
                else:
                    alpha = rd.number(f"{path}.alpha", a, 0.0, 10.0, True, False, "coded")
            elif design == "ccd":
                alpha = "rotatable"
            center = rd.integer(f"{path}.center", s.get("center", 3 if design == "bbd" else 5), 0, 100)
            ranges = None
            if "ranges" in s:
                if isinstance(s["ranges"], str):
                    ranges = rd.text(f"{path}.ranges", s["ranges"], ("steepest_ascent",))
                    if "steepest_ascent" not in out:
                        raise rd.error(f"{path}.ranges", "'steepest_ascent' needs the steepest-ascent "
                                       "stage, which is skipped", "a mapping name -> [low, high]")
                else:
                    ranges = ranges_map(f"{path}.ranges", s["ranges"], factors)
            data = _data_source(rd, f"{path}.data", s.get("data"), base)
            out["response_surface"] = ResponseSurfaceStage(design, factors, alpha, center, ranges,
                                                           reps, data)

    # -------------------------------------------------------------- surrogate
    if "surrogate" in st:
        path, s, skip, _ = _stage_common(rd, "surrogate", st["surrogate"], replicates)
        if not skip:
            kind = rd.text(f"{path}.kind", s.get("kind", "quadratic"), ("quadratic", "gp"))
            model = rd.text(f"{path}.model", s.get("model", "full"), ("full", "reduced"))
            resp = rd.name_list(f"{path}.responses", s["responses"], responses, "responses") \
                if "responses" in s else tuple(responses)
            if "response_surface" not in out:
                raise rd.error(path, "a surrogate is fitted to the response-surface runs, and that "
                               "stage is skipped", "skip: true, or a response_surface stage")
            out["surrogate"] = SurrogateStage(kind, model, resp)

    # -------------------------------------------------------------- optimisation
    if "optimisation" in st:
        path, s, skip, _ = _stage_common(rd, "optimisation", st["optimisation"], replicates)
        if not skip:
            if "surrogate" not in out:
                raise rd.error(path, "the optimisation runs on the surrogates, and the surrogate "
                               "stage is skipped", "skip: true, or a surrogate stage")
            objs_raw = rd.sequence(f"{path}.objectives", s.get("objectives"), "a list of objectives")
            if not objs_raw:
                raise rd.error(f"{path}.objectives", "the list is empty", "at least one objective")
            objs = []
            for i, o in enumerate(objs_raw):
                opath = f"{path}.objectives[{i}]"
                om = rd.mapping(opath, o, {"response": "", "kind": "", "target": ""},
                                required=("response",))
                resp = rd.text(f"{opath}.response", om["response"], list(out["surrogate"].responses))
                kind = rd.text(f"{opath}.kind", om.get("kind", "relative_error"),
                               ("relative_error", "minimize", "maximize"))
                target = None
                if kind == "relative_error":
                    if "target" in om:
                        target = rd.number(f"{opath}.target", om["target"])
                    elif resp in measurements:
                        target = measurements[resp].mean
                    else:
                        raise rd.error(opath, f"missing key 'target' (no measurement of {resp!r})",
                                       "a number, or a measurements entry")
                    if target == 0:
                        raise rd.error(f"{opath}.target", "a relative error needs a target other "
                                       "than 0", "a non-zero number")
                elif "target" in om:
                    raise rd.error(f"{opath}.target", f"a {kind} objective has no target",
                                   "leave target out, or kind: relative_error")
                if any(x.response == resp for x in objs):
                    raise rd.error(f"{opath}.response", f"{resp!r} has an objective already",
                                   "one objective per response")
                objs.append(Objective(resp, kind, target))
            pop = rd.integer(f"{path}.population", s.get("population", 200), 4, 100000)
            gen = rd.integer(f"{path}.generations", s.get("generations", 600), 1, 1000000)
            oseed = rd.integer(f"{path}.seed", s["seed"], 0, _MAX_SEED) if "seed" in s \
                else derive_seed(seed, "optimisation", 0, 0)
            compromise = rd.text(f"{path}.compromise", s.get("compromise", "minimax"),
                                 ("minimax", "utopia", "knee", "weights"))
            weights = None
            if compromise == "weights":
                if "weights" not in s:
                    raise rd.error(path, "missing key 'weights' (compromise: weights needs a weight "
                                   "per objective)", "weights: {response: weight >= 0}")
                wm = rd.mapping(f"{path}.weights", s.get("weights"), {o.response: "" for o in objs},
                                required=tuple(o.response for o in objs))
                weights = {k: rd.number(f"{path}.weights.{k}", v, 0.0) for k, v in wm.items()}
                if not any(weights.values()):
                    raise rd.error(f"{path}.weights", "every weight is zero", "a positive weight")
            elif "weights" in s:
                raise rd.error(f"{path}.weights", "weights go with compromise: weights",
                               "leave weights out, or compromise: weights")
            bounds = ranges_map(f"{path}.bounds", s["bounds"], None, allow_point=True) \
                if "bounds" in s else None
            allow = rd.boolean(f"{path}.allow_extrapolation", s["allow_extrapolation"]) \
                if "allow_extrapolation" in s else False
            on_unreach = rd.text(f"{path}.on_unreachable", s.get("on_unreachable", "stop"),
                                 ("stop", "continue", "extend"))
            extend = None
            if on_unreach == "extend":
                if "extend" not in s:
                    raise rd.error(path, "on_unreachable: extend needs the limits the extension "
                                   "may reach (key extend)", "extend: {limits: {name: [low, "
                                   "high]}, steps: 4, step: 1.0, center: 3}")
                em = rd.mapping(f"{path}.extend", s["extend"],
                                {"limits": "", "steps": "", "step": "", "center": ""},
                                required=("limits",))
                extend = {"limits": ranges_map(f"{path}.extend.limits", em["limits"], None),
                          "steps": rd.integer(f"{path}.extend.steps", em.get("steps", 4), 1, 20),
                          "step": rd.number(f"{path}.extend.step", em.get("step", 1.0), 0.0, 5.0,
                                            True),
                          "center": rd.integer(f"{path}.extend.center", em.get("center", 3), 1, 20)}
            elif "extend" in s:
                raise rd.error(f"{path}.extend", "extend goes with on_unreachable: extend",
                               "leave extend out, or on_unreachable: extend")
            out["optimisation"] = OptimisationStage(tuple(objs), pop, gen, oseed, compromise,
                                                    weights, bounds, allow, on_unreach, extend)

    # -------------------------------------------------------------- adaptive
    if "adaptive" in st:
        path = "stages.adaptive"
        s = rd.mapping(path, st["adaptive"], _STAGE_KEYS["adaptive"])
        skip = rd.boolean(f"{path}.skip", s["skip"]) if "skip" in s else False
        if not skip:
            for other in ("screening", "steepest_ascent", "response_surface", "surrogate",
                          "optimisation"):
                if other in out:
                    raise rd.error(path, f"the adaptive stage replaces stage {other}; a study "
                                   "runs one or the other", f"skip: true for stage {other}, or "
                                   "no adaptive stage")
            fs = factor_list(f"{path}.factors", s["factors"], False) if "factors" in s \
                else tuple(names)
            if not fs:
                raise rd.error(f"{path}.factors", "no factor to calibrate", "parameter names")
            targets = [r for r in responses if r in measurements]
            if not targets:
                raise rd.error(path, "no response has a measurement to calibrate against",
                               "a measurements entry")
            batch = rd.integer(f"{path}.batch", s.get("batch", 2), 1, 100)
            max_runs = rd.integer(f"{path}.max_runs", s.get("max_runs", 12), len(fs) + 1, 10000)
            initial = rd.integer(f"{path}.initial", s["initial"], len(fs) + 1, max_runs) \
                if "initial" in s else None
            tol = rd.number(f"{path}.tolerance_pct", s.get("tolerance_pct", 3.0), 0.0, 100.0,
                            True, True)
            on_unreach = rd.text(f"{path}.on_unreachable", s.get("on_unreachable", "stop"),
                                 ("stop", "continue"))
            rg = ranges_map(f"{path}.ranges", s["ranges"], fs) if "ranges" in s else None
            out["adaptive"] = AdaptiveStage(tuple(fs), initial, batch, max_runs, tol, on_unreach,
                                            rg)

    # -------------------------------------------------------------- verification
    if "verification" in st:
        path, s, skip, _ = _stage_common(rd, "verification", st["verification"], replicates)
        if not skip:
            reps = rd.integer(f"{path}.replicates", s.get("replicates", 5), 2, 1000)
            alpha = rd.number(f"{path}.alpha", s.get("alpha", 0.05), 0.0, 1.0, True, True)
            test = rd.text(f"{path}.test", s.get("test", "welch"), ("welch", "one_sample"))
            points = rd.integer(f"{path}.points", s.get("points", 1), 1, 100)
            params = None
            if "params" in s:
                pm = rd.mapping(f"{path}.params", s["params"], {n: "" for n in names})
                params = {}
                for n, v in pm.items():
                    q = next(q for q in parameters if q.name == n)
                    params[n] = rd.number(f"{path}.params.{n}", v, unit=q.unit)
            elif "optimisation" not in out and "adaptive" not in out:
                raise rd.error(path, "nothing to verify: the optimisation stage is skipped and no "
                               "params are given", "params: {name: value}, or an optimisation "
                               "or adaptive stage")
            resp = rd.name_list(f"{path}.responses", s["responses"], responses, "responses") \
                if "responses" in s else tuple(r for r in responses if r in measurements)
            for i, r in enumerate(resp):
                if r not in measurements:
                    raise rd.error(f"{path}.responses[{i}]", f"no measurement of {r!r} to compare "
                                   "with (key measurements)", ", ".join(measurements) or "none")
            if not resp:
                raise rd.error(path, "no response has a measurement to verify against",
                               "a measurements entry")
            data = _data_source(rd, f"{path}.data", s.get("data"), base)
            tol = rd.number(f"{path}.tolerance_pct", s.get("tolerance_pct", 3.0), 0.0, 100.0,
                            True, True)
            out["verification"] = VerificationStage(reps, alpha, test, points, params, resp, data,
                                                    tol)
    return Stages(**out)


def _check_coherence(rd, study: Study):
    lab = study.labtest.name
    if study.runs_dem and lab is None:
        first = next(s for s in DESIGN_STAGES
                     if getattr(study.stages, s) is not None and getattr(study.stages, s).data is None)
        raise rd.error(f"stages.{first}", "this stage runs the lab test, and no lab test is named "
                       "(key labtest.name)", "labtest: {name: ...}, or data: FILE.csv for the stage")
    if study.runs_dem:
        for i, p in enumerate(study.parameters):
            if p.maps_to is None:
                raise rd.error(f"parameters[{i}]", "missing key 'maps_to' (DEM runs need the "
                               "lab-test parameter)", ", ".join(_labtest_parameters(lab)))
    if not study.parameters and any(getattr(study.stages, s) is not None for s in DESIGN_STAGES[:3]):
        raise rd.error("parameters", "no parameters to design runs over", "a list of parameters")
    # designs known now must stay inside the physical range of every lab-test parameter
    # (a rotatable CCD's axial points lie beyond low/high; a given path may walk out)
    for stage, key in (("response_surface", "alpha"), ("steepest_ascent", "steps")):
        st = getattr(study.stages, stage)
        if st is None or st.data is not None or study.labtest.name is None:
            continue
        if stage == "response_surface" and (not isinstance(st.factors, tuple)
                                            or st.ranges == "steepest_ascent"):
            continue
        if stage == "steepest_ascent" and not isinstance(st.direction, dict):
            continue
        try:
            design = stage_design(study, stage)
        except UserError as exc:
            raise rd.error(f"stages.{stage}", str(exc), "a design calibrate.design can build") from None
        problems = design_problems(study, design)
        if problems:
            raise rd.error(f"stages.{stage}.{key}", problems[0],
                           "designs inside each lab-test parameter's physical range (narrow the "
                           "ranges, alpha: face or inscribed, or fewer steps)")
    # every data file: present, with the columns its stage needs
    for s in DESIGN_STAGES:
        st = getattr(study.stages, s)
        if st is not None and st.data is not None:
            _read_data(study, s, rd=rd)


def _check_labtest_builds(rd, study: Study, settings, fidelity):
    from calibrate.labtests import SETTING_UNITS, SettingError, make_labtest, to_si_settings

    for where, d in (("labtest.settings", settings), ("fidelity", fidelity)):
        try:
            to_si_settings(d, where)
        except SettingError as exc:
            raise rd.error(f"{where}.{exc.key}", exc.detail, exc.allowed) from None
    try:
        make_labtest(study.labtest.name, study.labtest_settings(), study.material_context())
    except SettingError as exc:
        where = "fidelity" if exc.key in fidelity else "labtest.settings"
        raise rd.error(f"{where}.{exc.key}", exc.detail, exc.allowed) from None
    except UserError as exc:
        # the lab test refused a value: find the setting its message names
        msg = str(exc)
        key = "fidelity" if fidelity and not settings else "labtest.settings"
        allowed = "what the lab test's message says"
        for k in sorted(list(settings) + list(fidelity), key=len, reverse=True):
            stem, unit = k, None
            for suffix, (factor, si) in sorted(SETTING_UNITS.items(), key=lambda i: -len(i[0])):
                if k.endswith(suffix) and len(k) > len(suffix):
                    stem, unit = k[: -len(suffix)], (suffix[1:], factor, si)
                    break
            if re.search(rf"\b{re.escape(stem)}\b", msg):
                key = f"{'labtest.settings' if k in settings else 'fidelity'}.{k}"
                if unit is not None:
                    allowed += (f" (in SI: {k} is passed as {stem} in {unit[2]}, x {unit[1]:g})")
                break
        raise rd.error(key, msg, allowed) from None


# ======================================================================================
# data files


def _read_data(study: Study, stage: str, rd: _Reader | None = None):
    import pandas as pd

    st = getattr(study.stages, stage)
    src = st.data
    where = f"stages.{stage}.data"

    def err(msg, allowed=None):
        if rd is not None:
            return rd.error(where, msg, allowed)
        return StudyError(study.path, where, msg, allowed)

    if not src.path.is_file():
        raise err(f"data file {src.path} not found", "an existing CSV file (relative to the study)")
    try:
        raw = pd.read_csv(src.path, comment="#", skipinitialspace=True, dtype=str,
                          keep_default_na=False)
    except Exception as exc:   # pandas raises many kinds for a bad CSV
        raise err(f"data file {src.path} is not a readable CSV ({type(exc).__name__}: {exc})",
                  "a CSV file with one header row ('#' lines are comments)") from None
    raw.columns = [str(c).strip() for c in raw.columns]
    rename = dict(src.columns)
    for p in study.parameters:
        if p.symbol in raw.columns and p.symbol not in rename and p.symbol != p.name:
            rename[p.symbol] = p.name
    for k in src.columns:
        if k not in raw.columns:
            raise err(f"data file {src.path} has no column {k!r} (key columns)",
                      ", ".join(raw.columns))
    df = raw.rename(columns=rename)
    if df.columns.duplicated().any():
        dup = df.columns[df.columns.duplicated()][0]
        raise err(f"data file {src.path}: column {dup!r} appears twice (after renaming)",
                  "each column once")
    factors = getattr(st, "factors", None)
    if stage == "verification":
        factors = [p.name for p in study.parameters if p.name in df.columns]
    elif not isinstance(factors, tuple):
        factors = [p.name for p in study.parameters if p.name in df.columns]
    responses = st.responses if stage == "verification" else study.responses
    missing = [n for n in list(factors) + list(responses) if n not in df.columns]
    if missing:
        what = "response" if missing[0] in responses else "parameter"
        raise err(f"data file {src.path} has no {what} column {missing[0]!r}",
                  "columns " + ", ".join(raw.columns))
    if not factors and stage != "verification":
        raise err(f"data file {src.path} has no parameter column",
                  ", ".join(p.name for p in study.parameters))
    out = pd.DataFrame()
    for n in list(factors) + list(responses):
        col = df[n].astype(str).str.strip()
        vals = pd.to_numeric(col, errors="coerce")
        bad = vals.isna().to_numpy() | ~np.isfinite(vals.to_numpy(dtype=float, na_value=np.nan))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise err(f"data file {src.path}, column {n!r}: data row {i + 1} is {col.iloc[i]!r}, "
                      "not a number", "numbers")
        out[n] = vals.astype(float).to_numpy()
    if len(out) == 0:
        raise err(f"data file {src.path} has no data rows", "at least one data row")
    return out


def load_stage_data(study: Study, stage: str):
    """The design and responses of a stage that reads them from its ``data:`` CSV, as a
    DataFrame with ``run_id``, parameter columns (units typed, by parameter name) and
    response columns."""
    st = study.stage(stage)
    if st is None or getattr(st, "data", None) is None:
        raise UserError(f"study {study.path}: stage {stage} takes no data file")
    df = _read_data(study, stage)
    df.insert(0, "run_id", np.arange(1, len(df) + 1))
    return df


# ======================================================================================
# designs, runs, seeds and keys


def stage_design(study: Study, stage: str, *, factors=None, ranges=None, coefficients=None,
                 ascent: bool | None = None, points=None):
    """The design table of a stage (DataFrame: ``run_id``, every parameter in the units typed,
    ``<factor>_coded``), as :mod:`calibrate.design` builds it.

    What a stage takes from earlier stages comes in as arguments: ``factors`` (names) where
    the study says "significant"; ``ranges`` {name: (low, high)} where it says
    "steepest_ascent"; for a steepest ascent along the screening direction, the first-order
    ``coefficients`` {name: coded coefficient} and ``ascent`` (True to climb); for
    verification, ``points`` (a list of {name: value}) where the study gives no ``params``.
    Parameters that are not factors hold their ``hold`` value in every row.
    """
    from calibrate import design as D

    st = study.stage(stage)
    if st is None:
        raise UserError(f"study {study.path}: stage {stage} is skipped")
    names = [p.name for p in study.parameters]

    def resolve_factors(value):
        if value == "significant":
            if factors is None:
                raise UserError(f"stage {stage}: the study takes its factors from screening; "
                                "pass factors=[...]")
            return tuple(study.parameter(f).name for f in factors)
        return tuple(value)

    def held(fs):
        return {p.name: p.hold for p in study.parameters if p.name not in fs}

    if stage == "screening":
        fs = st.factors
        df = D.plackett_burman(study.factor_ranges(fs), runs=st.runs, fixed=held(fs))
    elif stage == "steepest_ascent":
        if isinstance(st.direction, dict):
            fs = tuple(st.direction)
            start = {n: (st.start or {}).get(n, 0.5 * sum(study.parameter(n).range)) for n in fs}
            df = D.steepest_path(start, dict(st.direction), st.steps, fixed=held(fs))
        else:
            fs = resolve_factors(st.factors)
            if coefficients is None or ascent is None:
                raise UserError(f"stage {stage}: the direction comes from screening; pass "
                                "coefficients={name: coded coefficient} and ascent=True/False")
            df = D.steepest_from_model({n: float(coefficients[n]) for n in fs},
                                       study.factor_ranges(fs), st.steps, key_step=st.key_step,
                                       ascent=bool(ascent))
            for n, v in held(fs).items():
                df[n] = v
    elif stage == "response_surface":
        fs = resolve_factors(st.factors)
        box = study.factor_ranges(fs)
        if isinstance(st.ranges, dict):
            box.update({n: r for n, r in st.ranges.items() if n in box})
        if st.ranges == "steepest_ascent" or ranges is not None:
            if ranges is None:
                raise UserError(f"stage {stage}: the ranges come from the steepest ascent; pass "
                                "ranges={name: (low, high)}")
            box.update({study.parameter(n).name: tuple(r) for n, r in ranges.items()})
        if st.design == "bbd":
            df = D.box_behnken(box, center=st.center, fixed=held(fs))
        else:
            df = D.central_composite(box, alpha=st.alpha, center=st.center, fixed=held(fs))
    elif stage == "verification":
        pts = [st.params] if st.params is not None else points
        if not pts:
            raise UserError(f"stage {stage}: pass points=[{{name: value}}, ...] (the chosen "
                            "parameters)")
        import pandas as pd

        rows = []
        for pt in pts:
            pt = {study.parameter(k).name: float(v) for k, v in pt.items()}
            rows.append({n: pt.get(n, study.parameter(n).hold) for n in names})
        df = pd.DataFrame(rows)
        df.insert(0, "run_id", np.arange(1, len(df) + 1))
    else:
        raise UserError(f"stage {stage} has no design (stages with runs: {', '.join(DESIGN_STAGES)})")
    # every parameter as a column, in the study's order, after run_id
    lead = ["run_id"] + [c for c in df.columns if c == "std_order"]
    coded = [c for c in df.columns if c.endswith("_coded")]
    rest = [c for c in df.columns if c not in lead and c not in coded and c not in names]
    return df[lead + names + rest + coded].reset_index(drop=True)


def design_problems(study: Study, design) -> list[str]:
    """Design values outside the physical range of the lab-test parameter they map to
    (a restitution above 1, a negative friction...), one text per offending column."""
    out = []
    for p in study.parameters:
        if p.maps_to is None or p.name not in design.columns:
            continue
        lo, hi, lo_open, hi_open = _physical_range(p.maps_to)
        vals = design[p.name].to_numpy(dtype=float) * p.si_factor
        bad = (vals <= lo if lo_open else vals < lo) | (vals >= hi if hi_open else vals > hi)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            out.append(f"design row {i + 1} sets {p.name} = {vals[i] / p.si_factor:.6g} {p.unit}".rstrip(" -")
                       + f", outside the range of {p.maps_to} "
                       + _range_text(lo / p.si_factor, hi / p.si_factor, lo_open, hi_open, p.unit))
    return out


def derive_seed(master_seed: int, stage: str, row: int, replicate: int) -> int:
    """Seed (0 <= seed < 2^63) of one run: numpy SeedSequence of the master seed, spawned by
    (stage name hash, design row, replicate).  The same inputs give the same seed anywhere."""
    stage_code = int.from_bytes(hashlib.sha256(stage.encode()).digest()[:4], "little")
    ss = np.random.SeedSequence(entropy=int(master_seed),
                                spawn_key=(stage_code, int(row), int(replicate)))
    a, b = (int(x) for x in ss.generate_state(2, np.uint32))
    return ((a << 32) | b) >> 1


def run_key(stage: str, params: dict, replicate: int, seed: int) -> str:
    """Identity of a run: hex digest (16 chars) of stage, parameters (exact floats), replicate
    and seed."""
    doc = {"stage": stage, "replicate": int(replicate), "seed": int(seed),
           "params": {k: float(v).hex() for k, v in sorted(params.items())}}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def expand_runs(study: Study, stage: str, design, replicates: int | None = None) -> list[RunSpec]:
    """The runs of a stage: every design row (in order) times ``replicates`` (default the
    stage's), each with its SI lab-test parameters, derived seed and key."""
    st = study.stage(stage)
    reps = replicates if replicates is not None else (st.replicates if st is not None else study.replicates)
    if int(reps) < 1:
        raise UserError(f"stage {stage}: replicates must be >= 1, got {reps}")
    names = [p.name for p in study.parameters]
    specs = []
    records = design.to_dict("records")
    responses = st.responses if stage == "verification" and st is not None else study.responses
    for i, rec in enumerate(records):
        values = {n: float(rec[n]) for n in names if n in rec}
        params = study.lab_params(values)
        factors = {n: values.get(n, study.parameter(n).hold) for n in names}
        for r in range(int(reps)):
            seed = derive_seed(study.seed, stage, i, r)
            specs.append(RunSpec(stage, i, r, seed, params, factors,
                                 run_key(stage, params, r, seed), tuple(responses)))
    return specs


def plan_document(specs: list[RunSpec], labtest_ref, master_seed: int) -> dict:
    """What a stage's stored runs must agree with: the lab-test recipe and every planned run
    (row, replicate, seed, key, SI parameters).  The store compares it on resume."""
    return {
        "labtest": labtest_ref.describe() if labtest_ref is not None else None,
        "master_seed": int(master_seed),
        "runs": [{"row": s.row, "replicate": s.replicate, "seed": s.seed, "key": s.key,
                  "params": dict(s.params)} for s in specs],
    }


# ======================================================================================
# summary


def summarize(study: Study) -> list[str]:
    """Lines that say what the study will do (``calibrate check``)."""
    L = [f"study {study.name!r} ({study.path})", f"  master seed {study.seed}; output {study.output}"]
    if study.material is not None:
        m = study.material
        bits = []
        if m.length is not None:
            bits.append(f"axes {1e3 * m.length:g} x {1e3 * m.width:g} x {1e3 * m.thickness:g} mm")
        if m.volume is not None:
            bits.append(f"volume {1e9 * m.volume.mean:g} +/- {1e9 * m.volume.sd:g} mm^3 "
                        f"(cut at {m.volume.truncate_sd:g} sd)")
        if m.dem_density is not None:
            bits.append(f"density {m.dem_density:g} kg/m^3")
        if m.shear_modulus is not None:
            bits.append(f"G {m.shear_modulus / 1e6:g} MPa")
        if m.poisson is not None:
            bits.append(f"nu {m.poisson:g}")
        L.append(f"  material {m.name}: " + ", ".join(bits))
    lab = study.labtest
    if lab.name:
        L.append(f"  lab test {lab.name}" + (f" (wall {lab.wall})" if lab.wall else "")
                 + f"; responses {', '.join(lab.responses)}")
        if study.labtest_settings():
            L.append("  settings " + ", ".join(f"{k}={v}" for k, v in study.labtest_settings().items())
                     + (" (fidelity: " + ", ".join(study.fidelity) + ")" if study.fidelity else ""))
    else:
        L.append(f"  no lab test: responses {', '.join(lab.responses)} from data files")
    for r, m in study.measurements.items():
        L.append(f"  measured {r}: {m.mean:g} +/- {m.sd:g} (n = {m.n})")
    for p in study.parameters:
        L.append(f"  parameter {p.name} ({p.symbol}) -> {p.maps_to or '(data only)'}: "
                 f"{p.low:g}..{p.high:g} {p.unit}, held at {p.hold:g}")
    for f in study.fixed.values():
        L.append(f"  fixed {f.name} = {f.typed}")
    total = 0
    for s in STAGE_ORDER:
        st = getattr(study.stages, s)
        if st is None:
            L.append(f"  stage {s}: skipped")
            continue
        text = _stage_text(study, s, st)
        if s in DESIGN_STAGES:
            if st.data is not None:
                n_rows = len(_read_data(study, s))
                text += f"; responses from {st.data.path} ({n_rows} rows)"
            else:
                n = _static_run_count(study, s, st)
                if n is not None:
                    total += n
                    text += f"; {n} runs"
                elif s == "adaptive":
                    text += f"; {st.max_runs} runs at most, chosen as it goes"
                else:
                    text += "; runs set by the earlier stages"
        L.append(f"  stage {s}: {text}")
    r = study.runner
    where = f"Dask scheduler {r.scheduler}" if r.scheduler else \
        f"local workers: {r.workers or 'one per CPU core'}"
    L.append(f"  runner: {where}, {r.retries} retries of a lost run; on failure: {study.on_failure}")
    L.append(f"  DEM runs known before running: {total}")
    return L


def _stage_text(study, s, st) -> str:
    if s == "screening":
        return (f"Plackett-Burman {st.runs} runs on {', '.join(st.factors)} ({st.dummies} dummy "
                f"columns), alpha {st.alpha:g}, {st.replicates} replicate(s)")
    if s == "steepest_ascent":
        fs = st.factors if isinstance(st.factors, str) else ", ".join(st.factors)
        d = "from screening" if st.direction == "screening" else \
            ", ".join(f"{k} {v:+g}/step" for k, v in st.direction.items())
        return f"{st.steps} steps on {fs}, direction {d}, {st.sense} on {st.response}"
    if s == "response_surface":
        fs = st.factors if isinstance(st.factors, str) else ", ".join(st.factors)
        a = f", alpha {st.alpha}" if st.design == "ccd" else ""
        rg = "" if st.ranges is None else (" ranges from steepest ascent" if isinstance(st.ranges, str)
                                            else ", ranges " + ", ".join(f"{k} {lo:g}..{hi:g}" for k, (lo, hi)
                                                                         in st.ranges.items()))
        return f"{st.design} on {fs}{a}, {st.center} centre points{rg}, {st.replicates} replicate(s)"
    if s == "surrogate":
        return f"{st.kind} ({st.model}) for {', '.join(st.responses)}"
    if s == "optimisation":
        objs = ", ".join(f"{o.kind} {o.response}"
                         + (f" (target {o.target:g})" if o.target is not None else "")
                         for o in st.objectives)
        return (f"NSGA-II population {st.population}, {st.generations} generations, seed {st.seed}; "
                f"{objs}; compromise {st.compromise}")
    if s == "adaptive":
        init = st.initial if st.initial is not None else "2 x factors + 2"
        return (f"Gaussian processes choose the runs on {', '.join(st.factors)}: {init} "
                f"space-filling, then rounds of {st.batch}, at most {st.max_runs}")
    if s == "verification":
        pt = "the given point" if st.params else (
            "the adaptive stage's compromise" if study.stages.adaptive is not None
            else f"{st.points} Pareto point(s)")
        return f"{st.replicates} replicates at {pt}, {st.test} t-test at alpha {st.alpha:g}"
    return ""


def _static_run_count(study, s, st) -> int | None:
    try:
        if s == "screening":
            return st.runs * st.replicates
        if s == "steepest_ascent":
            return st.steps * st.replicates
        if s == "response_surface":
            if st.factors == "significant" or st.ranges == "steepest_ascent":
                return None
            return len(stage_design(study, s)) * st.replicates
        if s == "verification":
            return st.replicates * (1 if st.params else st.points)
    except UserError:
        return None
    return None
