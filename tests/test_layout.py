"""The house's layout: no import circles among our modules, and no module over 400 lines.

A circle (a imports b, b imports a, however lazily or only for type checking) means neither
file can be read, or moved, without the other; a module over 400 lines holds more than one
role. The walk reads the source with ``ast`` (nothing is imported), over the three packages:
``installation``, ``capture`` and ``render``.
"""
from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from helpers import ROOT

PACKAGES = ("installation", "capture", "render")
MAX_LINES = 400
# A module that cannot be split now, and why. Every entry must still be over the limit.
TOO_LONG: dict[str, str] = {}


def modules(root: Path, packages=PACKAGES) -> dict[str, Path]:
    """Dotted name -> file, a package by its ``__init__.py``."""
    found = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def _ours(name: str, known: dict[str, Path]) -> str | None:
    """The module of ours that ``name`` (a module, or a name inside one) lives in."""
    while name and name not in known:
        name = name.rpartition(".")[0]
    return name or None


def imports(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """Our modules that ``name`` imports anywhere in its file (also inside functions)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(_ours(alias.name, known) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([node.module] if node.module else []))
            for alias in node.names:
                target = f"{base}.{alias.name}"
                found.add(target if target in known else _ours(base, known))
    found.discard(None)
    found.discard(name)
    return found


def circles(root: Path, packages=PACKAGES) -> list[list[str]]:
    """Each group of modules that import one another round a circle, sorted."""
    known = modules(root, packages)
    names = sorted(known)
    index = {n: i for i, n in enumerate(names)}
    edges = [(index[a], index[b]) for a in names for b in imports(a, known[a], known)]
    rows, cols = zip(*edges) if edges else ((), ())
    graph = csr_matrix((np.ones(len(edges)), (rows, cols)), shape=(len(names),) * 2)
    _, label = connected_components(graph, directed=True, connection="strong")
    groups = [sorted(n for n in names if label[index[n]] == k) for k in np.unique(label)]
    return sorted(g for g in groups if len(g) > 1)


def test_no_module_imports_round_a_circle():
    found = circles(ROOT)
    assert not found, "import circles (break each with a third module or a callback): " + \
        "; ".join(" <-> ".join(g) for g in found)


def test_the_walk_finds_a_circle_and_resolves_relative_imports(tmp_path):
    """The walk itself: a lazy relative import closing a circle is found, a one-way chain and
    a name imported from a package (not a module) are not circles."""
    (tmp_path / "pkg" / "sub").mkdir(parents=True)
    files = {"pkg/__init__.py": "from .a import A\n",
             "pkg/a.py": "A = 1\ndef f():\n    from pkg.sub import b\n",
             "pkg/sub/__init__.py": "",
             "pkg/sub/b.py": "from ..a import A\nfrom . import c\n",
             "pkg/sub/c.py": "import pkg.sub\n",
             "pkg/d.py": "from pkg import A\n"}
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    known = modules(tmp_path, ("pkg",))
    assert imports("pkg.sub.b", known["pkg.sub.b"], known) == {"pkg.a", "pkg.sub.c"}
    assert imports("pkg.d", known["pkg.d"], known) == {"pkg"}
    assert circles(tmp_path, ("pkg",)) == [["pkg.a", "pkg.sub.b"]]
    (tmp_path / "pkg" / "sub" / "__init__.py").write_text("from pkg import d\n")
    assert circles(tmp_path, ("pkg",)) == [["pkg", "pkg.a", "pkg.d", "pkg.sub", "pkg.sub.b",
                                            "pkg.sub.c"]]


def test_no_module_is_over_400_lines():
    long = {}
    for path in modules(ROOT).values():
        lines = len(path.read_text().splitlines())
        if lines > MAX_LINES:
            long[path.relative_to(ROOT).as_posix()] = lines
    unexplained = {p: n for p, n in long.items() if p not in TOO_LONG}
    assert not unexplained, f"modules over {MAX_LINES} lines (split them by role): {unexplained}"
    stale = sorted(set(TOO_LONG) - set(long))
    assert not stale, f"no longer over {MAX_LINES} lines: drop them from TOO_LONG: {stale}"
