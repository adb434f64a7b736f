"""The bits of every method before the one-module-per-method redesign (issue 33).

``CASES`` are small runs of each method with its default options, plus the variants that take
the engine's other branches (R = 1, the sparse metrics, each estimator, the pool, ...).
``digest`` hashes what a user sees of a run: the final theta, every curve and the summary.
``python tests/golden_runs.py`` records this machine's hashes in ``tests/data/golden_runs.json``
(one recording per jaxlib release and CPU: XLA's CPU code and NumPy's BLAS kernels are chosen
for the CPU they run on, so another CPU rounds otherwise). Run it on main before a change, to
record a new machine, or for a change that is meant to change numbers, and say so in the commit.
"""

from __future__ import annotations

import hashlib
import json
import platform
from pathlib import Path

import numpy as np

DATA = Path(__file__).with_name("data") / "golden_runs.json"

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
}


def _hash(x) -> str:
    a = np.ascontiguousarray(np.asarray(x))
    return hashlib.sha256(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes()).hexdigest()[:16]


def digest(case: dict) -> dict:
    """Hashes of one case's final theta, curves and summary (one ``algorithms.run``)."""
    from pgexplore.algorithms import RunConfig, run, summarize

    program, states, curves = run(RunConfig(**case))
    out = {"theta": _hash(program.static.method.table(states.own))}  # the method's own table
    out.update({f"curve:{k}": _hash(v) for k, v in sorted(curves.items())})
    summary = summarize(program, states)
    out["summary"] = hashlib.sha256(json.dumps(summary, sort_keys=True, default=str).encode()
                                    ).hexdigest()[:16]
    return out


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


def recording(data: dict) -> dict | None:
    """The recording made with this jaxlib on this machine, else one made with this jaxlib
    whose machine was not recorded (the first recording's), else None."""
    same = [r for r in data["recordings"] if r["versions"]["jaxlib"] == versions()["jaxlib"]]
    here = machine()
    return (next((r for r in same if r.get("machine") == here), None)
            or next((r for r in same if "machine" not in r), None))


def main() -> None:
    from pgexplore import runtime

    runtime.configure(host_devices=max(2, runtime.host_device_count()))  # as tests/conftest.py
    data = json.loads(DATA.read_text()) if DATA.exists() else {"recordings": []}
    new = {"versions": versions(), "machine": machine(),
           "cases": {name: digest(case) for name, case in CASES.items()}}
    data["recordings"] = [r for r in data["recordings"]
                          if (r["versions"], r.get("machine")) != (new["versions"], new["machine"])]
    data["recordings"].append(new)
    DATA.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
