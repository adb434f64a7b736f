"""The tree stays easy to see (docs/architecture.md): no module over 400 lines, and the shared
engine (the loop, driver, program, records, schedules, steps, summary) names no method."""

from __future__ import annotations

import re
from pathlib import Path

import pgexplore
from pgexplore.algorithms.methods import REGISTRY

SRC = Path(pgexplore.__file__).parent
SHARED = ("loop.py", "driver.py", "program.py", "records.py", "schedules.py", "steps.py",
          "summary.py", "placement.py", "protocol.py", "resets.py", "metrics.py")


def test_no_module_is_over_400_lines():
    long = {str(p.relative_to(SRC)): n for p in SRC.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 400}
    assert not long, long


def test_the_shared_engine_names_no_method():
    # a method's name as a string literal ("ucbvi", 'explore'), where a branch on it would be
    names = "|".join(re.escape(n) for n in REGISTRY)
    literal = re.compile(rf"""["']({names})["']""")
    found = {f: literal.findall((SRC / "algorithms" / f).read_text()) for f in SHARED}
    assert not {f: v for f, v in found.items() if v}, found
    # the check can fail: the registry itself names them
    assert literal.search((SRC / "algorithms" / "methods" / "__init__.py").read_text())
