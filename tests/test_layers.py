"""The layered package: old module paths still import (with a DeprecationWarning), and every subpackage
imports only the layers below it."""

import ast
import importlib
import pathlib
import sys

import pytest

from el_tensegrity._deprecated import MOVED
from el_tensegrity._layers import RANK

PKG = pathlib.Path(__file__).resolve().parents[1] / "el_tensegrity"

@pytest.mark.parametrize("old", sorted(MOVED))
def test_old_module_path_warns_and_works(old):
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=MOVED[old].replace(".", r"\.")):
        mod = importlib.import_module(old)
    new = importlib.import_module(MOVED[old])
    for name in mod.__all__:
        assert getattr(mod, name) is getattr(new, name) or hasattr(new, name)


def _imports(path: pathlib.Path):
    tree = ast.parse(path.read_text())
    rel = path.relative_to(PKG).with_suffix("")
    parts = list(rel.parts)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = parts[:-node.level] if path.name != "__init__.py" else parts[:len(parts) - node.level]
            target = base + (node.module.split(".") if node.module else [])
            if not target:  # "from .. import x": the names are subpackages or package attributes
                for a in node.names:
                    yield a.name
            else:
                yield target[0]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("el_tensegrity."):
            yield node.module.split(".")[1]


def _top(path: pathlib.Path) -> str:
    return path.relative_to(PKG).parts[0].removesuffix(".py")


@pytest.mark.parametrize("path", sorted(p for p in PKG.rglob("*.py") if _top(p) in RANK),
                         ids=lambda p: str(p.relative_to(PKG)))
def test_imports_only_downward(path):
    own = _top(path)
    bad = sorted({t for t in _imports(path) if t in RANK and RANK[t] > RANK[own]})
    assert not bad, f"{path.relative_to(PKG)} (layer {own}) imports higher layers {bad}"
