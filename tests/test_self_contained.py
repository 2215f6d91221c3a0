"""The repository stands alone: no tracked file names a document outside it, the documents name only
tests that exist, and docs/tools/relink.py rewrites today's outside references into links to the
repository's own documents (docs/model.md, docs/drake.md, docs/outputs.md).
"""

from __future__ import annotations

import ast
import importlib.util
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Names of documents that live outside the repository, and the folder they live in.
OUTSIDE = ("MODEL.md", "DESIGN.md", "DRAKE_NOTES", "STYLE.md", "../shared", "/work/shared")
THIS_FILE = "tests/test_self_contained.py"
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
        if name == THIS_FILE:
            continue
        text = (root / name).read_bytes().decode("utf-8", errors="replace")
        for number, line in enumerate(text.splitlines(), 1):
            if any(word in line for word in OUTSIDE):
                hits.append(f"{name}:{number}: {line.strip()[:100]}")
    return hits


def test_no_tracked_file_names_a_document_outside_the_repository():
    """No tracked file (code, tests, docs, README) mentions MODEL.md, DESIGN.md, DRAKE_NOTES, STYLE.md or
    the shared folder beside the repository."""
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


def _load_relink():
    spec = importlib.util.spec_from_file_location("relink", ROOT / "docs" / "tools" / "relink.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    "old, new",
    [
        ("(MODEL.md 3.4)", "(docs/model.md §3.4)"),
        ("MODEL.md section 1.", "docs/model.md §1."),
        ("see MODEL.md §2–§4: stable", "see docs/model.md §2–§4: stable"),
        ("MODEL.md 3.2, 3.5, 3.6 written out", "docs/model.md §3.2, §3.5, §3.6 written out"),
        ("MODEL.md 1, caveat; erratum 14", "docs/model.md §1, caveat; erratum 14"),
        ("MODEL.md 1's table", "docs/model.md §1's table"),
        ("MODEL.md 3.1 and 3.3", "docs/model.md §3.1 and §3.3"),
        ("(MODEL 3.4)", "(docs/model.md §3.4)"),
        ("corrected in `../shared/MODEL.md` and", "corrected in `docs/model.md` and"),
        ("against MODEL.md and brute force", "against docs/model.md and brute force"),
        ("DRAKE_NOTES 0.3, pattern V4", "docs/drake.md §0.3, pattern V4"),
        ("(DRAKE_NOTES.md §0.3 and §2 show", "(docs/drake.md §0.3 and §2 show"),
        ("the JSON schema of DESIGN.md.", "the JSON schema of docs/outputs.md."),
        ("MODEL.md 6 reports agreement to 1e-9", "docs/model.md §6 reports agreement to 1e-9"),
    ],
)
def test_relink_maps_each_form_of_reference(old, new):
    """relink turns each form of reference found in the code into the repository's document and section."""
    assert _load_relink().relink(old) == new


def test_relink_wraps_the_docstrings_it_lengthens():
    """A one-line docstring pushed past 120 characters is wrapped before the reference; code is untouched."""
    relink = _load_relink()
    line = '    """' + "x" * 100 + ' (MODEL.md 1)."""'
    source = f"def f():\n{line}\n    return 'MODEL.md 1'\n"
    new = relink.relink(source)
    wrapped = relink.rewrap(new, set(source.splitlines()))
    assert wrapped.splitlines()[1:3] == ['    """' + "x" * 100, '    (docs/model.md §1)."""']
    assert wrapped.splitlines()[3] == "    return 'docs/model.md §1'"
    assert all(len(x) <= relink.LINE_LIMIT for x in wrapped.splitlines())


def test_relink_leaves_a_clone_with_no_outside_reference(tmp_path):
    """Run on a fresh clone of the repository, the script rewrites every reference and reports nothing
    left over; the clone then passes the outside-reference check."""
    _tracked(ROOT)
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True, capture_output=True)
    relink = _load_relink()
    assert relink.main(["--root", str(clone)]) == 0
    assert _outside_references(clone) == []
    assert relink.main(["--root", str(clone), "--check"]) == 0  # a second run has nothing to do
    # The outside-reference test is then expected to pass: the script removed its xfail marker.
    assert relink._XFAIL not in (clone / THIS_FILE).read_text()
