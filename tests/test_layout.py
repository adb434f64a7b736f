"""The tree stays easy to see (docs/architecture.md): no module over 400 lines, the engine
(``pgexplore/engine/``) imports nothing from ``pgexplore.methods`` and names no method but in
its registry, every family's package imports no JAX, and every built-in's registry line
names the options class its Method carries."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

import pgexplore
from pgexplore.engine import registry

SRC = Path(pgexplore.__file__).parent
ENGINE = sorted((SRC / "engine").glob("*.py"))


def test_no_module_is_over_400_lines():
    long = {str(p.relative_to(SRC)): n for p in SRC.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 400}
    assert not long, long


def imported(path: Path) -> set[str]:
    """Every module an ``import`` or ``from ... import`` of ``path`` names (absolute)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return out


def test_the_engine_imports_nothing_from_the_methods():
    found = {p.name: sorted(m for m in imported(p) if m.startswith("pgexplore.methods"))
             for p in ENGINE}
    assert not {f: v for f, v in found.items() if v}, found
    # the check can fail: a method module imports the engine and the methods
    assert any(m.startswith("pgexplore.methods") for m in
               imported(SRC / "methods" / "explore" / "pcpg.py"))


def test_the_engine_names_no_method_but_in_its_registry():
    # a method's name as a string literal ("ucbvi", 'explore'), where a branch on it would be
    names = "|".join(re.escape(n) for n in registry.REGISTRY)
    literal = re.compile(rf"""["']({names})["']""")
    found = {p.name: literal.findall(p.read_text()) for p in ENGINE if p.name != "registry.py"}
    assert not {f: v for f, v in found.items() if v}, found
    assert literal.search((SRC / "engine" / "registry.py").read_text())


@pytest.mark.parametrize("name", sorted(registry.REGISTRY))
def test_each_registry_line_names_the_config_of_its_method(name):
    assert registry.config_of(name) is registry.get(name).config


def test_the_options_and_the_families_load_without_jax():
    code = ("import sys; from pgexplore.engine import registry, config; "
            "[registry.config_of(n) for n in registry.names()]; "
            "import pgexplore.methods.pg, pgexplore.methods.explore, pgexplore.methods.value; "
            "print('jax' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_only_the_solver_asks_dense_or_lists():
    """``exact/solver.py`` decides, once per MDP, dense or successor lists; no other module
    tests an MDP's class (``isinstance(mdp, FiniteMDP)``, ``SparseMDP``)."""
    asks = re.compile(r"isinstance\([^)]*(FiniteMDP|SparseMDP)")
    found = sorted(str(p.relative_to(SRC)) for p in SRC.rglob("*.py") if asks.search(p.read_text()))
    assert found == ["exact/solver.py"], found
