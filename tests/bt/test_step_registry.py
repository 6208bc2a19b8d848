"""The step registry is the one source of step types: every pass derives from it.

A registered step type must come with everything the rest of pbd needs: a model
with a ``type`` literal, an example that validates, a label, a behaviour the
compiler can build, and a section of ``docs/task-language.md``.
"""

from __future__ import annotations

import re
from typing import get_args

import pytest
from pydantic import TypeAdapter

from pbd.bt.behaviours import BehaviourError, resolve
from pbd.bt.primitives.base import Primitive
from pbd.dsl import steps as s
from pbd.dsl.files import TaskFile
from pbd.dsl.step_plugins import installed_steps
from pbd.dsl.step_registry import DuplicateStep, StepKind
from pbd.dsl.steps import builtin_steps

from .helpers import REPO

DOC = REPO / "docs" / "task-language.md"
KINDS = installed_steps().kinds


def _doc_sections() -> set[str]:
    return set(re.findall(r"^### (\w+)", DOC.read_text(encoding="utf-8"), flags=re.M))


@pytest.mark.parametrize("kind", KINDS, ids=lambda k: k.name)
def test_every_step_type_has_model_example_label_behaviour_and_doc(kind: StepKind) -> None:
    registry = installed_steps()
    assert kind.example is not None, f"{kind.name} declares no example"
    step = TypeAdapter(registry.models.step).validate_python(kind.example)
    assert type(step).__name__ == kind.model.__name__
    assert step.type == kind.name
    assert registry.label(step).startswith(kind.name)
    assert registry.label(step.model_copy(update={"name": "my step"})) == "my step"
    behaviour = resolve(kind)
    assert (isinstance(behaviour, type) and issubclass(behaviour, Primitive)) or callable(behaviour)
    assert kind.name in _doc_sections(), f"docs/task-language.md has no section {kind.name}"


def test_the_union_and_the_type_names_derive_from_the_registry() -> None:
    registry = builtin_steps()
    assert registry.names == s.STEP_TYPES
    assert TaskFile.step_types == registry.names
    assert registry.models.task_file is TaskFile
    union, _discriminator = get_args(s.Step)
    assert get_args(union) == tuple(k.model for k in registry.kinds)


def test_primitives_are_leaves_and_composites_are_builders() -> None:
    leaves = {k.name for k in KINDS if isinstance(resolve(k), type)}
    assert leaves == {"Move", "Grasp", "Place", "LookAt", "Perceive", "Wait", "Confirm"}
    assert all(not k.children for k in KINDS if k.name in leaves)


def test_a_step_type_declared_twice_is_refused() -> None:
    with pytest.raises(DuplicateStep, match="'Move' is declared twice"):
        builtin_steps().with_kinds(s.MOVE)


def test_a_behaviour_of_another_kind_is_refused() -> None:
    wrong = StepKind(s.Wait, behaviour="pbd.bt.primitives.move:MoveBehaviour")
    with pytest.raises(BehaviourError, match="of kind 'Move'"):
        resolve(wrong)
    missing = StepKind(s.Wait, behaviour="pbd.bt.primitives.nowhere:Nothing")
    with pytest.raises(BehaviourError, match="cannot be imported"):
        resolve(missing)
