"""Every method's numbers are those recorded before a redesign (tests/golden_runs.py).

On a CPU with a recording of this jaxlib (tests/data/golden_runs.json), the JAX outputs (the
final theta, every curve) must be the same bits. On any machine, recorded or not, the summary
(float64, from NumPy/SciPy) must agree within ``SUMMARY_RTOL`` and the moments of theta and
the curves within ``MOMENT_RTOL`` (XLA's float32 code may round otherwise on an unrecorded
CPU, BLAS under another ``OPENBLAS_CORETYPE``): nothing float64 is hashed, nothing skipped.
"""

import functools
import json

import pytest

import golden_runs

DATA = json.loads(golden_runs.DATA.read_text())
BITS = golden_runs.bits_recording(DATA)
NAMES = sorted(golden_runs.CASES)


@functools.cache
def digest(name: str) -> dict:
    return golden_runs.digest(golden_runs.CASES[name])


@pytest.mark.parametrize("name", NAMES)
def test_the_values_as_recorded(name):
    want = golden_runs.values_recording(DATA, name)
    got = digest(name)["values"]
    diff = golden_runs.close(got["summary"], want["summary"], golden_runs.SUMMARY_RTOL,
                             golden_runs.SUMMARY_ATOL, "summary")
    diff += golden_runs.close(got["moments"], want["moments"], golden_runs.MOMENT_RTOL,
                              golden_runs.MOMENT_ATOL, "moments")
    assert not diff, diff[:10]


@pytest.mark.parametrize("name", NAMES)
def test_the_same_bits_on_a_recorded_cpu(name):
    if BITS is None or name not in BITS["cases"]:
        # the values test above still reads this case, within its tolerance
        pytest.skip(f"no bits of {name!r} recorded with jaxlib {golden_runs.versions()['jaxlib']} "
                    f"on this CPU ({golden_runs.machine()})")
    want = {k: v for k, v in BITS["cases"][name].items() if k != "summary"}  # older: float64 hash
    assert digest(name)["bits"] == want


def test_close_finds_a_difference_beyond_the_tolerance():
    assert not golden_runs.close({"a": [1.0, True]}, {"a": [1.0 + 1e-12, True]}, 1e-9, 0)
    assert golden_runs.close({"a": [1.0, True]}, {"a": [1.0 + 1e-8, True]}, 1e-9, 0)
    assert golden_runs.close({"a": [1.0, False]}, {"a": [1.0, True]}, 1e-9, 0)
    assert golden_runs.close([0.0], [1e-11], 1e-9, 1e-12)
    assert not golden_runs.close([float("nan")], [float("nan")], 1e-9, 0)
    assert golden_runs.close([float("nan")], [1.0], 1e-9, 0)
