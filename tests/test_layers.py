"""The package's layers import one way: model <- analysis <- sim <- studies <- report <- cli.

A module may import its own layer and the layers below it, never a layer above (imports inside
functions count too).  ``spinlin.errors``, ``spinlin._version``, ``spinlin._io`` and ``spinlin.data`` form the base
that every layer may use; the package ``__init__`` (the public API) and ``__main__`` may import
anything.  STYLE.md: "a layer rule that a test enforces keeps the architecture true".
"""

import ast
import shutil
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "spinlin"

#: Rank of each top-level part of the package; an import must not go to a higher rank.
LAYERS = {"errors": 0, "_version": 0, "_io": 0, "data": 0, "model": 1, "analysis": 2, "sim": 3, "studies": 4,
          "report": 5, "cli": 6}


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path, root: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import of a spinlin module in ``path``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    mod = _module_name(path, root)
    package = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "spinlin"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "spinlin":
                continue
            if target == "spinlin" or (node.level and not node.module):
                # ``from . import x``: each name may itself be a submodule
                found += [(node.lineno, f"{target}.{a.name}") for a in node.names]
            else:
                found.append((node.lineno, target))
    return found


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if len(parts) < 2:
        return None  # the package itself: the public API, allowed for nobody below it
    return LAYERS.get(parts[1])


def layer_violations(root: Path = PKG) -> list[str]:
    """Every import in ``root`` that points to a higher layer (or to the package ``__init__``)."""
    bad = []
    for path in sorted(root.rglob("*.py")):
        mod = _module_name(path, root)
        if mod in ("spinlin", "spinlin.__main__"):
            continue
        own = _layer(mod)
        if own is None:
            bad.append(f"{mod}: not in a known layer (add it to LAYERS)")
            continue
        for line, target in _imports(path, root):
            tgt = _layer(target)
            if tgt is None:
                bad.append(f"{mod}:{line} imports {target} (the package __init__, which loads every layer)")
            elif tgt > own:
                bad.append(f"{mod}:{line} imports {target} (layer {tgt} above its own {own})")
    return bad


def test_imports_point_down_the_pipeline():
    assert layer_violations() == []


def test_every_top_level_part_has_a_layer():
    parts = {p.stem if p.is_file() else p.name for p in PKG.iterdir()
             if (p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").exists()))}
    assert parts - {"__init__", "__main__"} == set(LAYERS)


@pytest.mark.parametrize("module, line", [
    ("model/_probe.py", "from ..analysis.hover import solve_hover"),            # model -> analysis
    ("analysis/_probe.py", "def f():\n    from ..sim import simulation\n"),    # inside a function
    ("sim/_probe.py", "import spinlin.studies.sweep"),                          # absolute import
    ("studies/_probe.py", "from .. import report"),                             # from-package import
    ("model/_probe.py", "from spinlin import monospinner"),                     # the public API
])
def test_layer_check_catches_upward_imports(tmp_path, module, line):
    # the check must be able to fail: a copy of the package with one upward import in it
    root = tmp_path / "spinlin"
    shutil.copytree(PKG, root, ignore=shutil.ignore_patterns("__pycache__", "*.csv"))
    (root / module).write_text(line + "\n")
    bad = layer_violations(root)
    assert len(bad) == 1 and "_probe" in bad[0], bad
