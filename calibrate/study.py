"""Study files: one YAML file names a whole calibration; loaded into dataclasses, validated.

A study names the material, the device walls, the lab test and its settings, the lab
measurements, the parameters to calibrate (with units and ranges), the fixed parameters, and
the stages: screening (Plackett-Burman), steepest ascent, response surface (Box-Behnken or
central composite), surrogate, optimization (NSGA-II) and verification.  Any stage can be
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
and prints a summary).  Each stage's block is read, designed, run and described by its module
in :mod:`calibrate.stages`; this module reads the rest and re-exports the stages' dataclasses.

Runs of a stage: :func:`stage_design` builds a stage's design table (parameters in the units
typed); :func:`expand_runs` turns it into :class:`RunSpec` s (design rows x replicates), each
with SI lab-test parameters, a seed derived from the master seed, the stage name, the design
row and the replicate (numpy SeedSequence), and a key that hashes (stage, parameters,
replicate, seed).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from calibrate.errors import UserError
from calibrate.stages import (DESIGN_STAGES, PB_SIZES, STAGE_ORDER, STAGES, AdaptiveStage,
                              Objective, OptimizationStage, ResponseSurfaceStage, ScreeningStage,
                              Stages, SteepestAscentStage, SurrogateStage, VerificationStage,
                              read_stages)
from calibrate.stages.reading import (MAX_SEED, AnyKeys, DataSource, Reader, StudyError, key_path,
                                      node_lines, range_text, show, to_float)

__all__ = [
    "StudyError", "Study", "SeedMaterial", "VolumeDistribution", "WallMaterial", "LabTestSpec",
    "Measurement", "Parameter", "FixedParameter", "DataSource", "ScreeningStage",
    "SteepestAscentStage", "ResponseSurfaceStage", "SurrogateStage", "Objective",
    "OptimizationStage", "VerificationStage", "AdaptiveStage", "RunnerConfig", "Stages", "RunSpec", "UNITS",
    "STAGE_ORDER", "DESIGN_STAGES", "load_study", "loads_study", "stage_design", "expand_runs",
    "derive_seed", "run_key", "plan_document", "load_stage_data", "summarize", "design_problems",
    "PB_SIZES",
]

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


def _physical_range(lab_name: str):
    for prefix in ("rolling_friction", "restitution", "friction"):
        if lab_name.startswith(prefix):
            return _PHYSICAL[prefix]
    if lab_name in _PHYSICAL:
        return _PHYSICAL[lab_name]
    if lab_name.startswith("bond_"):
        return _PHYSICAL["bond_"]
    return (-math.inf, math.inf, True, True)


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
    """A lab test: registry name (None: every stage reads data), the wall material it is
    made of, the user's settings and fidelity (as typed, unit suffixes included) and the
    responses used."""

    name: str | None
    wall: str | None
    settings: dict
    responses: tuple[str, ...]
    fidelity: dict = field(default_factory=dict)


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
class RunnerConfig:
    """Where runs go: ``workers`` local processes, or a Dask ``scheduler`` address;
    ``retries`` of a run whose worker was lost; Numba ``threads_per_worker``."""

    workers: int | None = None
    scheduler: str | None = None
    retries: int = 2
    threads_per_worker: int | None = None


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
    labtests: tuple[LabTestSpec, ...]
    measurements: dict
    parameters: tuple[Parameter, ...]
    fixed: dict
    stages: Stages

    # ---------------------------------------------------------------- look-ups
    @property
    def labtest(self) -> LabTestSpec:
        """The lab test of a one-test study; of a study with several (``labtests:``), the
        first (code that handles several iterates over :attr:`labtests`)."""
        return self.labtests[0]

    @property
    def fidelity(self) -> dict:
        """The fidelity of the (first) lab test, as typed."""
        return self.labtest.fidelity

    @property
    def responses(self) -> tuple[str, ...]:
        return tuple(r for spec in self.labtests for r in spec.responses)

    @property
    def has_labtest(self) -> bool:
        return any(spec.name is not None for spec in self.labtests)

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
        """A seed for a stage's own randomness (optimization), derived from the master seed."""
        return derive_seed(self.seed, stage, 0, 0)

    # ---------------------------------------------------------------- lab test
    def material_context(self, spec: LabTestSpec | None = None) -> dict:
        """The material, and the wall of lab test ``spec`` (default: the first), as the
        standard constructor keywords of a lab test (SI)."""
        spec = self.labtest if spec is None else spec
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
        wall = self.walls.get(spec.wall) if spec.wall else None
        if wall is not None:
            ctx["wall_density"] = wall.density
            ctx["wall_shear_modulus"] = wall.shear_modulus
            ctx["wall_poisson"] = wall.poisson
        return ctx

    def labtest_settings(self, spec: LabTestSpec | None = None) -> dict:
        """The settings passed to lab test ``spec`` (default: the first): its settings and
        fidelity."""
        spec = self.labtest if spec is None else spec
        return {**spec.settings, **spec.fidelity}

    def labtest_ref(self):
        """The picklable recipe of the lab test (:class:`calibrate.labtests.LabTestRef`), or
        of the lab tests a run makes one after the other (:class:`~calibrate.labtests.LabTestSuiteRef`)."""
        from calibrate.labtests import LabTestRef, LabTestSuiteRef

        if not self.has_labtest:
            raise UserError(f"study {self.path}: no lab test named (key labtest.name); every "
                            "stage takes its responses from data")
        refs = tuple(LabTestRef.of(spec.name, self.labtest_settings(spec), self.material_context(spec))
                     for spec in self.labtests)
        return refs[0] if len(refs) == 1 else LabTestSuiteRef(refs)

    def base_params(self) -> dict[str, float]:
        """Lab-test parameters (SI) every run shares: material values the test takes, then
        the fixed parameters."""
        out: dict[str, float] = {}
        accepted = _union(_labtest_parameters(spec.name) for spec in self.labtests)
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
    "labtests": "several lab tests, each run at every design point",
    "measurements": "lab measurements", "parameters": "calibrated parameters",
    "fixed": "fixed lab-test parameters", "stages": "the stages",
}
_MATERIAL_KEYS = {"name": "", "length_mm": "", "width_mm": "", "thickness_mm": "",
                  "volume_mm3": "", "density_kg_m3": "", "model_density_kg_m3": "",
                  "shear_modulus_mpa": "", "poisson": ""}
_WALL_KEYS = {"density_kg_m3": "", "shear_modulus_mpa": "", "poisson": ""}
_LABTEST_KEYS = {"name": "", "wall": "", "settings": "", "responses": ""}
_LABTESTS_ITEM_KEYS = {**_LABTEST_KEYS, "fidelity": ""}
_MEAS_KEYS = {"mean": "", "sd": "", "n": "", "unit": ""}
_PARAM_KEYS = {"name": "", "symbol": "", "maps_to": "", "unit": "", "low": "", "high": "",
               "hold": "", "description": ""}
_RUNNER_KEYS = {"workers": "", "scheduler": "", "retries": "", "threads_per_worker": ""}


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
        lines, dups = node_lines(root)
    except RecursionError:
        raise StudyError(path, "", "not valid YAML (nested too deeply)", "YAML") from None
    rd = Reader(path, lines)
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


def _build(rd: Reader, doc, path: Path) -> Study:
    top = rd.mapping("", doc, _TOP_KEYS, required=("seed",), what="a mapping of study keys")
    name = rd.text("name", top["name"]) if "name" in top else path.stem
    description = rd.text("description", top["description"]) if top.get("description") else ""
    seed = rd.integer("seed", top["seed"], 0, MAX_SEED)
    output = Path(rd.text("output", top["output"], what="a folder name")) if "output" in top \
        else Path("results") / path.stem
    replicates = rd.integer("replicates", top.get("replicates", 1), 1, 1000)
    on_failure = rd.text("on_failure", top.get("on_failure", "continue"), ("continue", "stop"))
    runner = _runner(rd, top.get("runner"))
    material = _material(rd, top["material"]) if "material" in top else None
    walls = _walls(rd, top.get("walls"))
    if "labtests" in top:
        for key in ("labtest", "fidelity"):
            if key in top:
                raise rd.error(key, f"{key!r} is given beside 'labtests'; a study with several lab "
                               "tests gives each its own name, wall, settings, fidelity and responses",
                               "labtest (and fidelity) for one test, or labtests: [...] for several")
        items = rd.sequence("labtests", top["labtests"], "a list of lab tests")
        if not items:
            raise rd.error("labtests", "the list is empty", "one entry per lab test")
        read = []
        for i, raw in enumerate(items):
            where = f"labtests[{i}]"
            entry = rd.mapping(where, raw, _LABTESTS_ITEM_KEYS, required=("name", "responses"))
            read.append(_labtest_spec(rd, where, entry, entry.get("fidelity"), f"{where}.fidelity",
                                      walls))
        names = [spec.name for spec, _ in read]
        if len(set(names)) < len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise rd.error("labtests", f"lab test {dup!r} is named twice",
                           "each lab test once (one test gives all its responses in one run)")
        seen: dict = {}
        for i, (spec, _) in enumerate(read):
            for r in spec.responses:
                if r in seen:
                    raise rd.error(f"labtests[{i}].responses", f"response {r!r} is also a response "
                                   f"of lab test {seen[r]!r}", "response names unique over the lab tests")
                seen[r] = spec.name
    else:
        labtest_raw = rd.mapping("labtest", top.get("labtest"), _LABTEST_KEYS)
        read = [_labtest_spec(rd, "labtest", labtest_raw, top.get("fidelity"), "fidelity", walls)]
    labtests = tuple(spec for spec, _ in read)
    classes = [cls for _, cls in read]
    responses = tuple(r for spec in labtests for r in spec.responses)
    units = {}
    for cls in classes:
        units.update(getattr(cls, "response_units", None) or {})
    measurements = _measurements(rd, top.get("measurements"), responses, units)
    accepted = (_union(getattr(cls, "parameters", ()) for cls in classes)
                if all(cls is not None for cls in classes) else None)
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
    stages = read_stages(rd, top.get("stages"), parameters, responses, measurements,
                         replicates, seed, path)
    study = Study(path=path, name=name, description=description, seed=seed, output=output,
                  replicates=replicates, on_failure=on_failure, runner=runner, material=material,
                  walls=walls, labtests=labtests, measurements=measurements,
                  parameters=parameters, fixed=fixed, stages=stages)
    _check_coherence(rd, study)
    for i, spec in enumerate(labtests):
        if spec.name is not None:
            where = "labtest" if len(labtests) == 1 and "labtests" not in top else f"labtests[{i}]"
            _check_labtest_builds(rd, study, spec, where)
    return study


def _union(groups) -> tuple[str, ...]:
    out: list[str] = []
    for g in groups:
        out += [x for x in g if x not in out]
    return tuple(out)


def _labtest_spec(rd, where: str, raw: dict, fidelity, fidelity_where: str, walls: dict):
    """One lab test as typed (``labtest`` with the top-level ``fidelity``, or an entry of
    ``labtests`` with its own): its :class:`LabTestSpec` and registered class (None for a
    study without a lab test)."""
    lab_name = None
    lab_cls = None
    if "name" in raw:
        from calibrate.labtests import LABTESTS, labtest_class

        lab_name = rd.text(f"{where}.name", raw["name"], list(LABTESTS))
        try:
            lab_cls = labtest_class(lab_name)
        except UserError as exc:
            raise rd.error(f"{where}.name", str(exc), ", ".join(LABTESTS.available())) from None
    wall = None
    if "wall" in raw:
        if not walls:
            raise rd.error(f"{where}.wall", "no walls are defined (key walls)",
                           "walls: {NAME: {density_kg_m3, shear_modulus_mpa, poisson}}")
        wall = rd.text(f"{where}.wall", raw["wall"], list(walls))
    elif len(walls) == 1:
        wall = next(iter(walls))
    elif len(walls) > 1 and lab_name is not None:
        raise rd.error(where, "missing key 'wall': several wall materials are defined",
                       ", ".join(walls))
    settings = rd.mapping(f"{where}.settings", raw.get("settings"),
                          AnyKeys(), what="a mapping of settings")
    if isinstance(fidelity, str):        # a lab test's named preset: fidelity: reduced
        fidelity = {"fidelity": rd.text(fidelity_where, fidelity, what="a preset name")}
    fidelity = rd.mapping(fidelity_where, fidelity, AnyKeys(),
                          what="a mapping of settings (or a preset name)")
    both = sorted(set(settings) & set(fidelity))
    if both:
        raise rd.error(f"{fidelity_where}.{both[0]}", f"{both[0]!r} is also in {where}.settings; "
                       "give it once", f"each setting in {where}.settings or in {fidelity_where}")

    declared = tuple(getattr(lab_cls, "responses", ()) or ())
    if "responses" in raw:
        if declared:
            responses = rd.name_list(f"{where}.responses", raw["responses"], declared,
                                     f"responses of lab test {lab_name!r}")
        else:
            responses = _free_names(rd, f"{where}.responses", raw["responses"])
    elif declared:
        responses = declared
    else:
        raise rd.error(where, "missing key 'responses'" + (
            f" (lab test {lab_name!r} does not declare its responses)" if lab_name else
            " (a study without a lab test names the responses of its data files)"),
            "a list of response names")
    return LabTestSpec(lab_name, wall, dict(settings), responses, dict(fidelity)), lab_cls


def _free_names(rd, path, value) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    seq = rd.sequence(path, value, "a list of names")
    out = []
    for i, v in enumerate(seq):
        if not isinstance(v, str) or not _NAME.match(v):
            raise rd.error(key_path(path, i), f"{show(v)} is not a name",
                           "letters, digits and _ , starting with a letter")
        if v in out:
            raise rd.error(key_path(path, i), f"{v!r} is named twice", "each name once")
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
            path, value = key_path(path, "mean"), value["mean"]
        elif "value" in value:
            path, value = key_path(path, "value"), value["value"]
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
            raise rd.error("material.volume_mm3.distribution", f"{show(v['distribution'])} is not "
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
    w = rd.mapping("walls", raw, AnyKeys(), what="a mapping of wall material names")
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
        elif isinstance(value, str) and to_float(value) is None:
            parts = value.strip().split()
            if len(parts) != 2:
                raise rd.error(path, f"{show(value)} is not a number with a unit",
                               f"e.g. '1.0 {next(iter(table))}' with a unit of " + ", ".join(table))
            value, unit = parts
            if unit not in table:
                raise rd.error(path, f"unit {unit!r} does not suit {lab} ({si})", ", ".join(table))
            vpath = path
        else:
            vpath = path
        if unit is None:
            if si != "-":
                raise rd.error(path, f"{lab} is in {si}: give the unit ('{show(value)} "
                               f"{next(iter(table))}' or {{value: ..., unit: ...}})", ", ".join(table))
            unit = "-"
        factor = table[unit]
        lo, hi, lo_open, hi_open = _physical_range(lab)
        x = rd.number(vpath, value, lo / factor if not math.isinf(lo) else lo,
                      hi / factor if not math.isinf(hi) else hi, lo_open, hi_open, unit)
        out[lab] = FixedParameter(lab, x * factor, str(typed))
    return out


def _check_coherence(rd, study: Study):
    if study.runs_dem and not study.has_labtest:
        first = next(s for s in DESIGN_STAGES
                     if getattr(study.stages, s) is not None and getattr(study.stages, s).data is None)
        raise rd.error(f"stages.{first}", "this stage runs the lab test, and no lab test is named "
                       "(key labtest.name)", "labtest: {name: ...}, or data: FILE.csv for the stage")
    if study.runs_dem:
        for i, p in enumerate(study.parameters):
            if p.maps_to is None:
                raise rd.error(f"parameters[{i}]", "missing key 'maps_to' (DEM runs need the "
                               "lab-test parameter)",
                               ", ".join(_union(_labtest_parameters(t.name) for t in study.labtests)))
    if not study.parameters and any(getattr(study.stages, s) is not None for s in DESIGN_STAGES[:3]):
        raise rd.error("parameters", "no parameters to design runs over", "a list of parameters")
    # designs known now must stay inside the physical range of every lab-test parameter
    # (a rotatable CCD's axial points lie beyond low/high; a given path may walk out)
    for stage in DESIGN_STAGES:
        st = getattr(study.stages, stage)
        known = getattr(STAGES[stage], "design_known_at_load", None)
        if (st is None or st.data is not None or not study.has_labtest or known is None
                or not known(st)):
            continue
        key = STAGES[stage].DESIGN_KEY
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


def _check_labtest_builds(rd, study: Study, spec: LabTestSpec, where: str):
    """Build lab test ``spec`` (read at ``where``: ``labtest``, whose fidelity is the
    top-level ``fidelity``, or ``labtests[i]``) once, so that a setting it refuses is an
    error naming the key now, not a failed run later."""
    from calibrate.labtests import SETTING_UNITS, SettingError, make_labtest, to_si_settings

    settings, fidelity = spec.settings, spec.fidelity
    s_where = f"{where}.settings"
    f_where = "fidelity" if where == "labtest" else f"{where}.fidelity"
    for path, d in ((s_where, settings), (f_where, fidelity)):
        try:
            to_si_settings(d, path)
        except SettingError as exc:
            raise rd.error(key_path(path, exc.key) if exc.key else path, exc.detail,
                           exc.allowed) from None
    try:
        make_labtest(spec.name, study.labtest_settings(spec), study.material_context(spec))
    except SettingError as exc:
        path = f_where if exc.key in fidelity else s_where
        # key_path quotes a key that is not a plain name (a newline would break the message)
        raise rd.error(key_path(path, exc.key) if exc.key else path, exc.detail,
                       exc.allowed) from None
    except UserError as exc:
        # the lab test refused a value: find the setting its message names
        msg = str(exc)
        key = f_where if fidelity and not settings else s_where
        allowed = "what the lab test's message says"
        for k in sorted(list(settings) + list(fidelity), key=len, reverse=True):
            stem, unit = k, None
            for suffix, (factor, si) in sorted(SETTING_UNITS.items(), key=lambda i: -len(i[0])):
                if k.endswith(suffix) and len(k) > len(suffix):
                    stem, unit = k[: -len(suffix)], (suffix[1:], factor, si)
                    break
            if re.search(rf"\b{re.escape(stem)}\b", msg):
                key = f"{s_where if k in settings else f_where}.{k}"
                if unit is not None:
                    allowed += (f" (in SI: {k} is passed as {stem} in {unit[2]}, x {unit[1]:g})")
                break
        raise rd.error(key, msg, allowed) from None


# ======================================================================================
# data files


def _read_data(study: Study, stage: str, rd: Reader | None = None):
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
    given_factors = getattr(STAGES[stage], "data_factors", None)
    if given_factors is not None:
        factors = given_factors(study, st, df.columns)
    elif not isinstance(factors, tuple):
        factors = [p.name for p in study.parameters if p.name in df.columns]
    responses = stage_responses(study, stage, st)
    missing = [n for n in list(factors) + list(responses) if n not in df.columns]
    if missing:
        what = "response" if missing[0] in responses else "parameter"
        raise err(f"data file {src.path} has no {what} column {missing[0]!r}",
                  "columns " + ", ".join(raw.columns))
    if not factors and given_factors is None:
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
    ``<factor>_coded``), as the stage's module builds it with :mod:`calibrate.design`.

    What a stage takes from earlier stages comes in as arguments: ``factors`` (names) where
    the study says "significant"; ``ranges`` {name: (low, high)} where it says
    "steepest_ascent"; for a steepest ascent along the screening direction, the first-order
    ``coefficients`` {name: coded coefficient} and ``ascent`` (True to climb); for
    verification, ``points`` (a list of {name: value}) where the study gives no ``params``.
    Parameters that are not factors hold their ``hold`` value in every row.
    """
    st = study.stage(stage)
    if st is None:
        raise UserError(f"study {study.path}: stage {stage} is skipped")
    module = STAGES[stage]
    if not hasattr(module, "design"):
        raise UserError(f"stage {stage} has no design (stages with runs: {', '.join(DESIGN_STAGES)})")
    df = module.design(study, st, DesignInputs(study, stage, factors, ranges, coefficients,
                                               ascent, points))
    # every parameter as a column, in the study's order, after run_id
    names = [p.name for p in study.parameters]
    lead = ["run_id"] + [c for c in df.columns if c == "std_order"]
    coded = [c for c in df.columns if c.endswith("_coded")]
    rest = [c for c in df.columns if c not in lead and c not in coded and c not in names]
    return df[lead + names + rest + coded].reset_index(drop=True)


@dataclass(frozen=True)
class DesignInputs:
    """What :func:`stage_design` hands a stage's ``design``: the study, the stage's name and
    what it takes from earlier stages (see :func:`stage_design`)."""

    study: Study
    stage: str
    factors: list | None = None
    ranges: dict | None = None
    coefficients: dict | None = None
    ascent: bool | None = None
    points: list | None = None

    def resolve_factors(self, value) -> tuple[str, ...]:
        """The stage's factors: as the study names them, or the ``factors`` passed in where
        it says "significant"."""
        if value == "significant":
            if self.factors is None:
                raise UserError(f"stage {self.stage}: the study takes its factors from screening; "
                                "pass factors=[...]")
            return tuple(self.study.parameter(f).name for f in self.factors)
        return tuple(value)

    def held(self, fs) -> dict:
        """name -> hold value of every parameter that is not a factor."""
        return {p.name: p.hold for p in self.study.parameters if p.name not in fs}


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
                       + range_text(lo / p.si_factor, hi / p.si_factor, lo_open, hi_open, p.unit))
    return out


def stage_responses(study: Study, stage: str, st) -> tuple[str, ...]:
    """The responses the runs of a stage measure: the study's, unless the stage names its own
    (the verification compares only some)."""
    own = getattr(STAGES[stage], "responses", None)
    return tuple(own(study, st)) if st is not None and own is not None else tuple(study.responses)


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
    responses = stage_responses(study, stage, st)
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
    for lab in study.labtests:
        if lab.name:
            L.append(f"  lab test {lab.name}" + (f" (wall {lab.wall})" if lab.wall else "")
                     + f"; responses {', '.join(lab.responses)}")
            if study.labtest_settings(lab):
                L.append("  settings " + ", ".join(f"{k}={v}" for k, v in study.labtest_settings(lab).items())
                         + (" (fidelity: " + ", ".join(lab.fidelity) + ")" if lab.fidelity else ""))
        else:
            L.append(f"  no lab test: responses {', '.join(lab.responses)} from data files")
    if len(study.labtests) > 1:
        L.append(f"  each run makes the {len(study.labtests)} lab tests one after the other, "
                 "with the same parameters and seed")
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
        text = STAGES[s].describe(study, st)
        if s in DESIGN_STAGES:
            if st.data is not None:
                n_rows = len(_read_data(study, s))
                text += f"; responses from {st.data.path} ({n_rows} rows)"
            else:
                n = STAGES[s].planned_runs(study, st)
                if isinstance(n, int):
                    total += n
                    text += f"; {n} runs"
                else:
                    text += f"; {n}"
        L.append(f"  stage {s}: {text}")
    r = study.runner
    where = f"Dask scheduler {r.scheduler}" if r.scheduler else \
        f"local workers: {r.workers or 'one per CPU core'}"
    L.append(f"  runner: {where}, {r.retries} retries of a lost run; on failure: {study.on_failure}")
    L.append(f"  DEM runs known before running: {total}")
    return L
