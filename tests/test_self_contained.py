"""The repository stands alone: no tracked file names a document outside it (the background
documents the project was first written from; their content is in docs/model.md, docs/drake.md and
docs/outputs.md), and the documents name only tests that exist.
"""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# The names of the background documents outside the repository and of the folder they live in, as
# a pattern that does not match its own source (so this file is checked like every other).
OUTSIDE = re.compile(r"MODEL\.md|DESIGN\.md|DRAKE[_]NOTES|STYLE\.md|\.\./shared|/work[/]shared")
TEST_REFERENCE = re.compile(r"(tests/\w+\.py)::(\w+)")


def _tracked(root: Path) -> list[str]:
    if shutil.which("git") is None or not (root / ".git").exists():
        pytest.skip("needs a git checkout of the repository (the list of tracked files)")
    out = subprocess.run(["git", "ls-files", "-z"], cwd=root, capture_output=True, check=True).stdout
    return [name for name in out.decode().split("\0") if name and (root / name).is_file()]


def _outside_references(root: Path) -> list[str]:
    """'path:line: text' for every tracked file's line (binary files included) naming an OUTSIDE document."""
    hits = []
    for name in _tracked(root):
        text = (root / name).read_bytes().decode("utf-8", errors="replace")
        for number, line in enumerate(text.splitlines(), 1):
            if OUTSIDE.search(line):
                hits.append(f"{name}:{number}: {line.strip()[:100]}")
    return hits


def test_no_tracked_file_names_a_document_outside_the_repository():
    """No tracked file (code, tests, docs, README) mentions a background document outside the
    repository (the model, design, pydrake-notes and style documents) or the folder beside it
    that holds them."""
    hits = _outside_references(ROOT)
    assert not hits, f"{len(hits)} outside references, e.g.\n" + "\n".join(hits[:20])


def test_documents_name_only_tests_that_exist():
    """Every tests/FILE.py::NAME cited in README.md and docs/*.md is a test function of that file."""
    documents = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    cited = {(m.group(1), m.group(2)) for doc in documents for m in TEST_REFERENCE.finditer(doc.read_text())}
    assert len(cited) > 40  # the errata table of docs/model.md alone names more
    defined = {}
    missing = []
    for path, name in sorted(cited):
        if path not in defined:
            tree = ast.parse((ROOT / path).read_text()) if (ROOT / path).exists() else ast.Module(body=[])
            defined[path] = {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}
        if name not in defined[path]:
            missing.append(f"{path}::{name}")
    assert not missing, "cited but not defined: " + ", ".join(missing)
