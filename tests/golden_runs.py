"""The bits of every method before a redesign, and their values within a stated tolerance.

``CASES`` are small runs of each method with its default options, plus the variants that take
the engine's other branches (R = 1, the sparse metrics, each estimator, the pool, ...).
``digest`` reads what a user sees of a run, in two parts:

- ``bits``: SHA-256 hashes of the JAX outputs (the final theta, every curve), which are bit
  for bit the same for one jaxlib on one CPU (XLA picks its CPU code for the CPU it runs on);
- ``values``: the summary as numbers (its float64 entries come from NumPy/SciPy, whose BLAS
  kernels round otherwise on another CPU or under another ``OPENBLAS_CORETYPE``) and the
  float64 moments of theta and each curve (sum, sum of squares, NaN count), read on any
  machine with the tolerances below.

``python tests/golden_runs.py`` adds this machine's recording to ``tests/data/golden_runs.json``
(one per jaxlib release and CPU). Run it on main before a change, to record a new machine, or
for a change that is meant to change numbers, and say so in the commit.
"""

from __future__ import annotations

import hashlib
import json
import math
import platform
from pathlib import Path

import numpy as np

DATA = Path(__file__).with_name("data") / "golden_runs.json"

# The summary's float64 entries (final errors, NumPy/SciPy solves): relative 1e-9, and 1e-12
# absolute for the entries that are 0 (an error of a solved run).
SUMMARY_RTOL, SUMMARY_ATOL = 1e-9, 1e-12
# The moments of JAX's float32 tables and curves on a machine or jaxlib with no recording of
# its bits: XLA may fuse or reorder float32 arithmetic there (a few ulps an entry, 6e-8 each).
MOMENT_RTOL, MOMENT_ATOL = 1e-5, 1e-6

SMALL = dict(mdp="crossroads:depth=4", runs=3, episodes=240, checkpoint_every=100, seed=5)
EXPLORE = dict(SMALL, episodes=1500, checkpoint_every=700, explore_steps=3, estimate_episodes=20,
               ensemble_size=4)
CASES: dict[str, dict] = {
    "pg": dict(SMALL, algorithm="pg"),
    "phased": dict(SMALL, algorithm="phased"),
    "pg-bonus": dict(SMALL, algorithm="pg-bonus"),
    "explore": dict(EXPLORE, algorithm="explore"),
    "pcpg": dict(EXPLORE, algorithm="pcpg"),
    "maxent": dict(EXPLORE, algorithm="maxent"),
    "random": dict(SMALL, algorithm="random"),
    "qlearning": dict(SMALL, algorithm="qlearning"),
    "ucb-q": dict(SMALL, algorithm="ucb-q"),
    "ucbvi": dict(SMALL, algorithm="ucbvi"),
    "optimistic-npg": dict(SMALL, algorithm="optimistic-npg"),
    # recorded before the H-step plan, the Johnk draw and the exact posterior on small MDPs
    # (the defaults since)
    "psrl": dict(SMALL, algorithm="psrl", acts="stationary", draw="gamma"),
    "psrl-plan": dict(SMALL, algorithm="psrl", draw="gamma", elsewhere="one"),
    "psrl-plan-johnk": dict(SMALL, algorithm="psrl", draw="johnk", elsewhere="one"),
    "rlsvi": dict(SMALL, algorithm="rlsvi"),
    # the other branches of the engine
    "pg-one-run-rms": dict(SMALL, algorithm="pg", runs=1, step_rule="rms", minibatch=2),
    "pg-sparse-metrics": dict(SMALL, mdp="crossroads:depth=40", algorithm="pg", episodes=120),
    "pg-generative-ac": dict(SMALL, mdp="riverswim", algorithm="pg", sampling="generative",
                             estimator="actor-critic"),
    "pg-nstep-uniform": dict(SMALL, mdp="gridworld", algorithm="pg", sampling="uniform",
                             estimator="nstep", episodes=120),
    "pg-td-lambda-theory": dict(SMALL, algorithm="phased", estimator="td-lambda", preset="theory"),
    "explore-thesis": dict(EXPLORE, algorithm="explore", preset="theory"),
    "explore-pool-state-rms": dict(EXPLORE, algorithm="explore", ensemble_pool=2,
                                   explore_step_rule="rms-state", mdp="riverswim"),
    "ucbvi-stochastic-one-run": dict(SMALL, mdp="riverswim", algorithm="ucbvi", runs=1),
    "qlearning-sparse": dict(SMALL, mdp="crossroads:depth=40", algorithm="qlearning", episodes=120),
    "optimistic-npg-stochastic": dict(SMALL, mdp="stochastic-chain:n_states=6",
                                      algorithm="optimistic-npg"),
    "psrl-stochastic": dict(SMALL, mdp="stochastic-chain:n_states=6", algorithm="psrl",
                            acts="stationary", draw="gamma"),
    "psrl-plan-stochastic": dict(SMALL, mdp="stochastic-chain:n_states=6", algorithm="psrl",
                                 resample_every=2, draw="gamma", elsewhere="one"),
    "psrl-plan-johnk-stochastic": dict(SMALL, mdp="stochastic-chain:n_states=6",
                                       algorithm="psrl", draw="johnk", elsewhere="one"),
    "rlsvi-stochastic": dict(SMALL, mdp="stochastic-chain:n_states=6", algorithm="rlsvi"),
}


def _hash(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    return hashlib.sha256(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes()).hexdigest()[:16]


def _moments(a: np.ndarray) -> list[float]:
    """float64 sum and sum of squares of the finite entries, and the number of NaNs."""
    x = np.asarray(a, np.float64)
    finite = x[np.isfinite(x)]
    return [float(finite.sum()), float((finite ** 2).sum()), int(np.isnan(x).sum())]


def digest(case: dict) -> dict:
    """One case's ``bits`` and ``values`` (one ``algorithms.run``)."""
    from pgexplore.algorithms import RunConfig, run, summarize

    program, states, curves = run(RunConfig(**case))
    arrays = {"theta": np.asarray(program.static.method.table(states.own))}  # the method's table
    arrays.update({f"curve:{k}": np.asarray(v) for k, v in sorted(curves.items())})
    summary = json.loads(json.dumps(summarize(program, states), default=str))
    return {"bits": {k: _hash(v) for k, v in arrays.items()},
            "values": {"summary": summary, "moments": {k: _moments(v) for k, v in arrays.items()}}}


def versions() -> dict:
    import jax
    import jaxlib

    return {"jax": jax.__version__, "jaxlib": jaxlib.__version__, "numpy": np.__version__}


def machine() -> dict:
    """The CPU a recording is for: the architecture, the model name and a hash of the feature
    flags (from /proc/cpuinfo where there is one)."""
    model, flags = platform.processor(), ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and not model:
                model = value.strip()
            if key.strip() in ("flags", "Features") and not flags:
                flags = " ".join(sorted(value.split()))
    except OSError:
        pass
    return {"arch": platform.machine(), "cpu": model,
            "flags": hashlib.sha256(flags.encode()).hexdigest()[:12]}


def bits_recording(data: dict) -> dict | None:
    """The recording of this jaxlib on this CPU, whose bits a run here must match; else None."""
    here = (versions()["jaxlib"], machine())
    return next((r for r in data["recordings"]
                 if (r["versions"]["jaxlib"], r.get("machine")) == here), None)


def values_recording(data: dict, name: str) -> dict:
    """The values of case ``name`` to compare with on any machine: this jaxlib's recording
    where it has them, else the newest recording that has them."""
    have = [r for r in data["recordings"] if name in r.get("values", {})]
    if not have:
        raise LookupError(f"no recording has the values of case {name!r}: "
                          "run `python tests/golden_runs.py` on main")
    same = [r for r in have if r["versions"]["jaxlib"] == versions()["jaxlib"]]
    return (same or have)[-1]["values"][name]


def close(got, want, rtol: float, atol: float, where: str = "") -> list[str]:
    """Where ``got`` and ``want`` (JSON values) differ: numbers beyond the tolerance, anything
    else unequal; empty if they agree."""
    if isinstance(want, dict) and isinstance(got, dict):
        if got.keys() != want.keys():
            return [f"{where}: keys {sorted(got)} != {sorted(want)}"]
        return [d for k in want for d in close(got[k], want[k], rtol, atol, f"{where}.{k}")]
    if isinstance(want, list) and isinstance(got, list):
        if len(got) != len(want):
            return [f"{where}: length {len(got)} != {len(want)}"]
        return [d for i, (g, w) in enumerate(zip(got, want, strict=True))
                for d in close(g, w, rtol, atol, f"{where}[{i}]")]
    numbers = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (got, want))
    if numbers and (math.isclose(got, want, rel_tol=rtol, abs_tol=atol)
                    or (math.isnan(got) and math.isnan(want))):
        return []
    return [] if got == want else [f"{where}: {got!r} != {want!r}"]


def main() -> None:
    from pgexplore import runtime

    runtime.configure(host_devices=max(2, runtime.host_device_count()))  # as tests/conftest.py
    data = json.loads(DATA.read_text()) if DATA.exists() else {"recordings": []}
    digests = {name: digest(case) for name, case in CASES.items()}
    new = {"versions": versions(), "machine": machine(),
           "cases": {name: d["bits"] for name, d in digests.items()},
           "values": {name: d["values"] for name, d in digests.items()}}
    data["recordings"] = [r for r in data["recordings"]
                          if (r["versions"], r.get("machine")) != (new["versions"], new["machine"])]
    data["recordings"].append(new)
    DATA.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
