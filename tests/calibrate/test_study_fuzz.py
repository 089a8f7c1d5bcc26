"""Mangled study files get a named StudyError (a UserError), never another exception.

Two generators: structural edits of the example study (a key dropped, renamed or added, a
value replaced by anything YAML can hold) and raw text edits (characters cut, inserted or
swapped, lines duplicated), so both the schema checks and the YAML reader are exercised.
A file that survives the edits must load into a Study that can be summarised and whose
static designs can be built.
"""
import copy
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from calibrate.errors import UserError
from calibrate.study import StudyError, loads_study, stage_design, summarize

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE_TEXT = (ROOT / "studies" / "drop_restitution.yaml").read_text()
EXAMPLE = yaml.safe_load(EXAMPLE_TEXT)
NAME = ROOT / "studies" / "fuzzed.yaml"       # messages name it; nothing is written there

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-10**30, max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(["rotatable", "ccd", "bbd", "significant", "screening", "steepest_ascent",
                     "e_sw", "mu_sw", "restitution", "steel", "drop", "MPa", "mm", "-", "4e6",
                     "13.2 MPa", "0.5 mm", "nan", "-1", "1e400", "skip", "data.csv", ""]),
)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=6)
keys = st.one_of(st.text(max_size=10), st.sampled_from(
    ["skip", "factors", "alpha", "design", "runs", "unit", "low", "high", "maps_to", "data",
     "replicates", "seed", "weights", "params", "direction", "ranges", "start", "mean", "sd"]))


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


ALL_PATHS = [p for p in _paths(EXAMPLE) if p]


def _edit(doc, path, op, value, new_key):
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    last = path[-1]
    if op == "delete":
        del parent[last]
    elif op == "replace":
        parent[last] = value
    elif op == "rename" and isinstance(parent, dict):
        parent[new_key] = parent.pop(last)
    elif op == "add" and isinstance(parent[last], dict):
        parent[last][new_key] = value
    elif op == "add" and isinstance(parent[last], list):
        parent[last].append(value)
    else:
        parent[last] = value


edits = st.lists(st.tuples(st.sampled_from(ALL_PATHS),
                           st.sampled_from(["delete", "replace", "rename", "add"]),
                           values, keys), min_size=1, max_size=4)


def _load_only_named_errors(text: str):
    try:
        study = loads_study(text, NAME)
    except StudyError as exc:
        assert isinstance(exc, UserError)
        msg = str(exc)
        assert msg.startswith(f"file {NAME}"), msg
        assert "\n" not in msg, msg
        return None
    # it is valid: what calibrate check does with it must work too
    summarize(study)
    rs = study.stages.response_surface
    static = rs is not None and isinstance(rs.factors, tuple) and rs.ranges != "steepest_ascent"
    if static and rs.data is None:
        stage_design(study, "response_surface")
    return study


def test_a_setting_named_by_a_newline_is_quoted_in_the_one_line_message():
    """Found by the fuzz test below: the key of an unknown lab-test setting went into the
    message's key path as typed, a newline and all."""
    doc = copy.deepcopy(EXAMPLE)
    doc["labtest"]["settings"]["\n"] = None
    with pytest.raises(StudyError, match=r"key labtest\.settings\['\\n'\]: lab test 'drop' has no setting"):
        loads_study(yaml.safe_dump(doc, sort_keys=False), NAME)
    _load_only_named_errors(yaml.safe_dump(doc, sort_keys=False))


@settings(max_examples=250, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(edits)
def test_structural_edits_give_named_errors(ops):
    doc = copy.deepcopy(EXAMPLE)
    for path, op, value, new_key in ops:
        try:
            _edit(doc, path, op, value, new_key)
        except (KeyError, IndexError, TypeError):
            continue            # an earlier edit removed the path: skip this one
    try:
        text = yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)
    except yaml.YAMLError:
        return
    _load_only_named_errors(text)


YAML_CHARS = list(" :-[]{}\n\t#&*!|>'\",.0123456789abcxyz%@`")
text_edits = st.lists(st.tuples(st.integers(0, len(EXAMPLE_TEXT)), st.integers(0, 40),
                                st.sampled_from(["cut", "insert", "dup_line", "swap"]),
                                st.text(alphabet=st.sampled_from(YAML_CHARS), max_size=8)),
                      min_size=1, max_size=5)


@settings(max_examples=250, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(text_edits)
def test_text_edits_give_named_errors(ops):
    text = EXAMPLE_TEXT
    for pos, n, op, chars in ops:
        pos = min(pos, len(text))
        if op == "cut":
            text = text[:pos] + text[pos + n:]
        elif op == "insert":
            text = text[:pos] + chars + text[pos:]
        elif op == "dup_line":
            start = text.rfind("\n", 0, pos) + 1
            end = text.find("\n", pos)
            end = len(text) if end < 0 else end
            text = text[:end] + "\n" + text[start:end] + text[end:]
        else:
            text = text[:pos] + text[pos + n:pos + 2 * n] + text[pos:pos + n] + text[pos + 2 * n:]
    _load_only_named_errors(text)


@settings(max_examples=60, deadline=None, database=None)
@given(values)
def test_any_yaml_document_gives_a_named_error_or_a_study(doc):
    try:
        text = yaml.safe_dump(doc)
    except yaml.YAMLError:
        return
    _load_only_named_errors(text)
