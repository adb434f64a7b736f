"""Every method's bits are those recorded before the one-module-per-method redesign.

The recorded hashes (tests/data/golden_runs.json, from ``tests/golden_runs.py``: the first on
the main branch before the redesign, on a machine not recorded; the AMD EPYC one on main at
fff3a26, whose bits matched the first recording on the first machine) pin the final theta,
each curve and the summary of a small run of each method and of the variants that reach the
engine's other branches. XLA's kernels can
round otherwise in another jaxlib release or on another CPU, so the test compares with the
recording of this jaxlib on this machine (``golden_runs.recording``; one whose machine was not
recorded stands for any), and skips, saying why, where there is none.
"""

import json

import pytest

import golden_runs

RECORDED = golden_runs.recording(json.loads(golden_runs.DATA.read_text()))


@pytest.mark.skipif(RECORDED is None,
                    reason=f"no hashes recorded with jaxlib {golden_runs.versions()['jaxlib']} "
                           "on this machine: run `python tests/golden_runs.py` on main first")
@pytest.mark.parametrize("name", sorted(golden_runs.CASES))
def test_the_same_bits_as_before_the_redesign(name):
    assert golden_runs.digest(golden_runs.CASES[name]) == RECORDED["cases"][name]
