"""Reading a study file: typed access to the parsed YAML whose errors name the file, the line,
the key path and what is allowed (:class:`StudyError`), and what every stage's reader shares
(:class:`StageReader`: the study's parameters and responses, the stages read before it).

:mod:`calibrate.study` reads the study's own keys with it, each stage module of
:mod:`calibrate.stages` its ``stages.<name>`` block.
"""
from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from calibrate.errors import UserError

MAX_SEED = 2 ** 63 - 1


def range_text(lo, hi, lo_open, hi_open, unit="") -> str:
    u = f" {unit}" if unit and unit != "-" else ""
    if math.isinf(hi):
        return f"{'>' if lo_open else '>='} {lo:g}{u}"
    if math.isinf(lo):
        return f"{'<' if hi_open else '<='} {hi:g}{u}"
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}{u}"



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


def key_path(path: str, key) -> str:
    if isinstance(key, int) and not isinstance(key, bool):
        return f"{path}[{key}]"
    key = str(key)
    if not re.fullmatch(r"[\w\-+]+", key):     # a key with spaces, dots, newlines...: quoted
        return f"{path}[{key!r}]"
    return f"{path}.{key}" if path else key


def node_lines(root) -> tuple[dict[str, int], list[tuple[str, int, int]]]:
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
                sub = key_path(path, key)
                if key in seen and key != "<<":
                    dups.append((sub, seen[key], knode.start_mark.line + 1))
                seen[key] = knode.start_mark.line + 1
                lines[sub] = knode.start_mark.line + 1
                stack.append((sub, vnode))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                stack.append((key_path(path, i), item))
    return lines, dups


class Reader:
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
            raise self.error(path, f"expected {what}, got {kind_of(value)}",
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
            raise self.error(key_path(path, k), msg, "keys " + ", ".join(keys))
        missing = [k for k in required if k not in value]
        if missing:
            raise self.error(path, f"missing key {missing[0]!r}",
                             "required keys " + ", ".join(required))
        return value

    def sequence(self, path, value, what="a list") -> list:
        if not isinstance(value, list):
            raise self.error(path, f"expected {what}, got {kind_of(value)}", what)
        return value

    # -------------------------------------------------------------- scalars
    def number(self, path, value, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False,
               unit="", what="a number") -> float:
        x = to_float(value)
        allowed = range_text(lo, hi, lo_open, hi_open, unit)
        if x is None:
            raise self.error(path, f"{show(value)} is not {what}", allowed)
        if not math.isfinite(x):
            raise self.error(path, f"{show(value)} must be finite", allowed)
        if (x <= lo if lo_open else x < lo) or (x >= hi if hi_open else x > hi):
            raise self.error(path, f"{show(value)} is out of range", allowed)
        return x

    def integer(self, path, value, lo=None, hi=None) -> int:
        x = to_float(value)
        lo_t = -math.inf if lo is None else lo
        hi_t = math.inf if hi is None or hi >= 2 ** 62 else hi
        allowed = "a whole number " + range_text(lo_t, hi_t, False, False)
        if isinstance(value, int) and not isinstance(value, bool):
            n = value
        elif x is not None and math.isfinite(x) and float(x).is_integer() and abs(x) < 2 ** 63:
            n = int(x)
        else:
            raise self.error(path, f"{show(value)} is not a whole number", allowed)
        if (lo is not None and n < lo) or (hi is not None and n > hi):
            raise self.error(path, f"{n} is out of range", allowed)
        return n

    def text(self, path, value, choices=None, what="text") -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.error(path, f"{show(value)} is not {what}",
                             ", ".join(choices) if choices else None)
        value = value.strip()
        if choices is not None and value not in choices:
            hint = difflib.get_close_matches(value, list(choices), n=1, cutoff=0.6)
            msg = f"{value!r} is not allowed" + (f" (did you mean {hint[0]!r}?)" if hint else "")
            raise self.error(path, msg, ", ".join(choices))
        return value

    def boolean(self, path, value) -> bool:
        if not isinstance(value, bool):
            raise self.error(path, f"{show(value)} is not true or false", "true, false")
        return value

    def name_list(self, path, value, choices, what="names", allow_word: str | None = None):
        """A list of names from ``choices`` (or the single word ``allow_word``)."""
        if allow_word is not None and value == allow_word:
            return allow_word
        allowed = (f"{allow_word} or " if allow_word else "") + "a list of " + ", ".join(choices)
        if isinstance(value, str):
            value = [v.strip() for v in value.split(",")] if "," in value else [value]
        if not isinstance(value, list) or not value:
            raise self.error(path, f"expected a list of {what}, got {show(value)}", allowed)
        out = []
        for i, v in enumerate(value):
            if not isinstance(v, str) or v not in choices:
                raise self.error(key_path(path, i), f"{show(v)} is not one of the {what}", allowed)
            if v in out:
                raise self.error(key_path(path, i), f"{v!r} is named twice", allowed)
            out.append(v)
        return tuple(out)


def kind_of(value) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"{value!r} (true/false)"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, str):
        return f"text {show(value)}"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    return f"{type(value).__name__} {show(value)}"


def show(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def to_float(value) -> float | None:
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



class AnyKeys(dict):
    """A key set that takes every name (lab-test settings are checked by the lab test)."""

    def __contains__(self, key):
        return True

    def __iter__(self):
        return iter(["any setting of the lab test"])



@dataclass(frozen=True)
class DataSource:
    """Responses from a CSV file instead of DEM runs; ``columns`` renames CSV columns to
    study names (parameter names or symbols, responses)."""

    path: Path
    columns: dict = field(default_factory=dict)




def read_data_source(rd, path, raw, base: Path) -> DataSource | None:
    if raw is None:
        return None
    if isinstance(raw, str):
        spec = {"file": raw}
    else:
        spec = rd.mapping(path, raw, {"file": "", "columns": ""}, required=("file",),
                          what="a file name or {file, columns}")
    f = rd.text(f"{path}.file" if not isinstance(raw, str) else path, spec["file"],
                what="a file name")
    cols = rd.mapping(f"{path}.columns", spec.get("columns"), AnyKeys(),
                      what="a mapping CSV column -> study name")
    for k, v in cols.items():
        if not isinstance(v, str) or not v:
            raise rd.error(f"{path}.columns.{k}", f"{show(v)} is not a name",
                           "a parameter name or symbol, or a response")
    p = Path(f)
    if not p.is_absolute():
        p = base / p
    return DataSource(p, dict(cols))



class StageReader:
    """What a stage's reader gets: the :class:`Reader`, the study's parameters, responses,
    measurements, default replicates, master seed and folder (data files are relative to it),
    and ``read``: the stages read so far, name -> stage (a skipped stage is absent)."""

    def __init__(self, rd: Reader, parameters, responses, measurements, replicates: int,
                 seed: int, file: Path):
        self.rd = rd
        self.parameters = parameters
        self.names = [p.name for p in parameters]
        self.symbols = {p.symbol: p.name for p in parameters}
        self.responses = responses
        self.measurements = measurements
        self.replicates = replicates
        self.seed = seed
        self.base = file.parent
        self.read: dict = {}

    def parameter(self, name: str):
        return next(q for q in self.parameters if q.name == name)

    def common(self, name: str, raw, keys: dict):
        """The stage's mapping checked against ``keys``: (key path, mapping, skip, replicates)."""
        rd = self.rd
        path = f"stages.{name}"
        s = rd.mapping(path, raw, keys)
        skip = rd.boolean(f"{path}.skip", s["skip"]) if "skip" in s else False
        reps = rd.integer(f"{path}.replicates", s["replicates"], 1, 1000) if "replicates" in s \
            else self.replicates
        return path, s, skip, reps

    def factor_list(self, path, value, allow_significant):
        """Parameter names (or symbols) as names, or the word "significant" if allowed."""
        if isinstance(value, list):
            value = [self.symbols.get(v, v) if isinstance(v, str) else v for v in value]
        return self.rd.name_list(path, value, self.names, "parameters",
                                 "significant" if allow_significant else None)

    def ranges_map(self, path, value, allow_point=False):
        """name -> (low, high) in the units typed; with ``allow_point`` one value holds the
        factor there (optimization bounds)."""
        rd = self.rd
        r = rd.mapping(path, value, {n: "" for n in self.names},
                       what="a mapping name -> [low, high]")
        res = {}
        for n, v in r.items():
            if allow_point and not isinstance(v, (list, dict, bool)):
                x = rd.number(f"{path}.{n}", v, unit=self.parameter(n).unit)
                res[n] = (x, x)
                continue
            seq = v if isinstance(v, list) else None
            if seq is None or len(seq) != 2:
                raise rd.error(f"{path}.{n}", f"expected [low, high], got {show(v)}", "[low, high]")
            p = self.parameter(n)
            lo = rd.number(f"{path}.{n}[0]", seq[0], unit=p.unit)
            hi = rd.number(f"{path}.{n}[1]", seq[1], unit=p.unit)
            if not hi > lo:
                raise rd.error(f"{path}.{n}", f"high ({hi:g}) must exceed low ({lo:g})", "low < high")
            res[n] = (lo, hi)
        return res

    def data_source(self, path, raw):
        return read_data_source(self.rd, path, raw, self.base)
