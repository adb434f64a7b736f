"""Every method's bits are those recorded before the one-module-per-method redesign.

The recorded hashes (tests/data/golden_runs.json, from ``tests/golden_runs.py`` on the main
branch before the redesign) pin the final theta, each curve and the summary of a small run of
each method and of the variants that reach the engine's other branches. XLA's kernels can
round otherwise in another jaxlib release, so the test runs only on the release they were
recorded with (CI installs it; elsewhere it says why it skipped).
"""

import json

import pytest

import golden_runs

RECORDED = json.loads(golden_runs.DATA.read_text())


@pytest.mark.skipif(golden_runs.versions()["jaxlib"] != RECORDED["versions"]["jaxlib"],
                    reason=f"hashes recorded with jaxlib {RECORDED['versions']['jaxlib']}")
@pytest.mark.parametrize("name", sorted(golden_runs.CASES))
def test_the_same_bits_as_before_the_redesign(name):
    assert golden_runs.digest(golden_runs.CASES[name]) == RECORDED["cases"][name]
