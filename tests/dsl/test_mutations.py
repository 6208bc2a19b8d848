"""Property: validation of a randomly damaged task never raises; every finding is located.

Valid example files are mutated at random (keys deleted, types changed, junk
inserted, numbers turned into strings, keys duplicated, text truncated or
garbled), written next to the original so their includes still resolve, and
validated. Whatever comes back must point at a place that exists in the
damaged document (or at the parent of a missing field) with a line >= 1.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pbd.dsl import validate_paths
from pbd.dsl.jsonsource import JsonSyntaxError, parse_json
from pbd.dsl.schema import all_field_names

from .helpers import copy_examples, read

SOURCES = [
    "wafer_tray_stacking.json",
    "machine_tending.json",
    "sort_parts.json",
    "tasks/go_home.json",
    "objects/trays.json",
    "objects/parts.json",
]

junk = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**6), 10**6)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=8)
    | st.sampled_from(["Move", "Grasp", "$tray", "wafer_tray#1", "home", "object", "target"]),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3)
    ),
    max_leaves=6,
)
keys = st.sampled_from(all_field_names()) | st.text(max_size=6)


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return copy_examples(tmp_path_factory.mktemp("mutants"))


def _slots(node: Any, out: list) -> list:
    """Every (container, key) of the document, depth first."""
    if isinstance(node, dict):
        for key in node:
            out.append((node, key))
            _slots(node[key], out)
    elif isinstance(node, list):
        for i in range(len(node)):
            out.append((node, i))
            _slots(node[i], out)
    return out


def _containers(node: Any) -> list:
    found = [node] if isinstance(node, (dict, list)) else []
    for container, key in _slots(node, []):
        if isinstance(container[key], (dict, list)):
            found.append(container[key])
    return found


def _mutate_tree(data: st.DataObject, doc: Any) -> None:
    op = data.draw(st.sampled_from(["delete", "junk", "stringify", "wrap", "insert", "copy"]))
    slots = _slots(doc, [])
    container, key = data.draw(st.sampled_from(slots))
    if op == "delete":
        del container[key]
    elif op == "junk":
        container[key] = data.draw(junk)
    elif op == "stringify":
        numbers = [(c, k) for c, k in slots if isinstance(c[k], (int, float))] or [(container, key)]
        c, k = data.draw(st.sampled_from(numbers))
        c[k] = str(c[k])
    elif op == "wrap":
        container[key] = data.draw(st.sampled_from([[container[key]], {"value": container[key]}]))
    elif op == "insert":
        target = data.draw(st.sampled_from(_containers(doc)))
        if isinstance(target, dict):
            target[data.draw(keys)] = data.draw(junk)
        else:
            target.insert(data.draw(st.integers(0, len(target))), data.draw(junk))
    else:  # copy an element or value somewhere else of the same container
        if isinstance(container, list) and container:
            container.append(json.loads(json.dumps(container[key])))
        else:
            container[data.draw(keys)] = json.loads(json.dumps(container[key]))


def _mutate_text(data: st.DataObject, text: str) -> str:
    op = data.draw(
        st.sampled_from(["none", "truncate", "duplicate-key", "delete-char", "insert-char"])
    )
    if op == "none":
        return text
    at = data.draw(st.integers(0, len(text) - 1))
    if op == "truncate":
        return text[:at]
    if op == "delete-char":
        return text[:at] + text[at + 1 :]
    if op == "insert-char":
        return text[:at] + data.draw(st.sampled_from(list('{}[],:"\\ 0a-.e\n'))) + text[at:]
    quoted_keys = [i for i in range(len(text)) if text.startswith('":', i)]
    end = data.draw(st.sampled_from(quoted_keys))
    start = text.rindex('"', 0, end)
    copy = text[start : end + 2] + " " + json.dumps(data.draw(junk)) + ", "
    return text[:start] + copy + text[start:]


def _resolves(doc: Any, pointer: str) -> bool:
    if pointer == "":
        return True
    node = doc
    for raw in pointer[1:].split("/"):
        part = raw.replace("~1", "/").replace("~0", "~")
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        else:
            return False
    return True


def _assert_located(path: Path, report) -> None:
    text = path.read_text(encoding="utf-8")
    try:
        doc, _ = parse_json(text)
    except JsonSyntaxError:
        doc = None
    lines = text.count("\n") + 1
    for d in report.diagnostics:
        assert d.severity in ("error", "warning")
        assert d.code and d.message
        assert 1 <= d.line <= lines, d
        assert d.column >= 1, d
        assert d.format_text().startswith(f"{report.file}:{d.line}:{d.column}: {d.severity}[")
        if doc is None:
            assert d.code == "json-syntax" and d.pointer == "", d
            continue
        parent = d.pointer.rsplit("/", 1)[0] if d.pointer else ""
        assert _resolves(doc, d.pointer) or _resolves(doc, parent), d
    if not report.valid:
        assert any(d.severity == "error" for d in report.diagnostics)


@settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(data=st.data())
def test_mutated_files_give_located_diagnostics_and_never_raise(tree, data):
    source = tree / data.draw(st.sampled_from(SOURCES))
    doc = read(source)
    for _ in range(data.draw(st.integers(1, 3))):
        if _slots(doc, []):
            _mutate_tree(data, doc)
    text = _mutate_text(data, json.dumps(doc, indent=data.draw(st.sampled_from([None, 2]))))
    mutant = source.parent / "_mutant.json"
    mutant.write_text(text, encoding="utf-8")

    paths = [mutant]
    if source.parent.name == "objects":  # also through a task that uses the damaged library
        first = read(source)["objects"][0]["name"]
        user = {
            "schema_version": 1,
            "name": "uses_the_mutant",
            "objects": [{"include": "_mutant.json"}],
            "steps": [{"type": "Perceive", "objects": [first]}, {"type": "Grasp", "object": first}],
        }
        paths.append(source.parent / "_user.json")
        paths[-1].write_text(json.dumps(user), encoding="utf-8")

    reports = validate_paths(paths)

    assert Path(reports[0].file) == mutant
    for report in reports:
        _assert_located(Path(report.file), report)
