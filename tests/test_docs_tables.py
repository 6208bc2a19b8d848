"""The docs' tables match the tree: every path they name exists, and the layout and
architecture tables name every package there is."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
PATH = re.compile(r"^(pbd|docs|examples|benchmarks|schemas|tests)/[\w./-]*$")


def table_cells(doc: Path) -> list[tuple[int, str]]:
    """(line, backticked text) of every table row of ``doc``."""
    return [
        (n, token)
        for n, line in enumerate(doc.read_text(encoding="utf-8").splitlines(), 1)
        if line.startswith("|")
        for token in re.findall(r"`([^`]+)`", line)
    ]


def packages(under: Path) -> list[str]:
    return sorted(p.name for p in under.iterdir() if (p / "__init__.py").is_file())


def test_every_path_a_table_names_exists() -> None:
    missing = [
        f"{doc.relative_to(ROOT)}:{n}: {token}"
        for doc in DOCS
        for n, token in table_cells(doc)
        if PATH.match(token) and not (ROOT / token.rstrip("/")).exists()
    ]
    assert not missing, missing


def test_the_readme_layout_names_every_package_and_backend() -> None:
    named = {token.rstrip("/") for _, token in table_cells(ROOT / "README.md")}
    wanted = [f"pbd/{p}" for p in packages(ROOT / "pbd")]
    wanted += [f"pbd/cell/{p}" for p in packages(ROOT / "pbd" / "cell")]
    assert [w for w in wanted if w not in named] == []


def test_the_architecture_table_names_every_top_level_module() -> None:
    named = {token for _, token in table_cells(ROOT / "docs" / "architecture.md")}
    modules = packages(ROOT / "pbd") + sorted(
        p.stem for p in (ROOT / "pbd").glob("*.py") if p.stem not in ("__init__", "py")
    )
    assert [m for m in modules if f"pbd.{m}" not in named] == []
