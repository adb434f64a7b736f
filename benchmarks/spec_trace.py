"""How often following an MDP through ``prepare`` and ``summarize`` returns to a file it has
already left: the call sequence of pgexplore's own Python functions (``sys.setprofile``),
collapsed to the files they live in, for a spec, a dense MDP of 42 states and successor lists.
Run it under each tree and compare the two outputs:

    PYTHONPATH=OLD/src python benchmarks/spec_trace.py > old.json
    PYTHONPATH=NEW/src python benchmarks/spec_trace.py > new.json

``places``: the distinct (file, function) pairs called; ``files``: the distinct files;
``returns``: the times the call sequence's files come back to one they have left (A B A counts
1), every call counted (loops too); ``reader_returns``: the same over the places in the order
of their first call, each once, as a reader following the MDP through the code meets them.
Exact counts of one run's host-side calls (the engine's JAX functions were compiled before).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

CASES = {
    "crossroads-42-dense": dict(mdp="crossroads:depth=40", algorithm="pg", runs=2, episodes=20),
    "deepsea-30-dense": dict(mdp="deepsea:size=30", algorithm="ucbvi", runs=2, episodes=20),
    "random-sparse": dict(mdp="random-sparse:n_states=2000", algorithm="pg", runs=2, episodes=20),
}


def trace(fn) -> dict:
    import pgexplore

    root = str(Path(pgexplore.__file__).parent)
    calls: list[tuple[str, str]] = []

    def profile(frame, event, arg):
        if event == "call" and frame.f_code.co_filename.startswith(root):
            calls.append((frame.f_code.co_filename[len(root) + 1:], frame.f_code.co_name))

    sys.setprofile(profile)
    try:
        fn()
    finally:
        sys.setprofile(None)
    first = list(dict.fromkeys(calls))  # each place once, in the order a reader meets it
    return {"places": len(first), "files": len({f for f, _ in calls}),
            "returns": _returns([f for f, _ in calls]), "reader_returns": _returns([f for f, _ in first])}


def _returns(files: list[str]) -> int:
    """How often the sequence comes back to a file it has left (A B A: 1)."""
    seen, returns, last = set(), 0, None
    for f in files:
        if f != last:
            returns += f in seen
            seen.add(f)
            last = f
    return returns


def main() -> None:
    from pgexplore import runtime

    runtime.configure()
    from pgexplore.algorithms import RunConfig, prepare, run, summarize
    from pgexplore.mdp.io import load_mdp

    out = {}
    for name, case in CASES.items():
        config = RunConfig(**case, metrics_every=10)
        run(config)  # compile once: the trace follows the host side, not the tracing of JAX
        mdp = load_mdp(config.mdp)
        program = prepare(config, mdp)
        _, states, _ = run(config, mdp)
        out[f"{name}: load and prepare"] = trace(lambda c=config: prepare(c, load_mdp(c.mdp)))
        out[f"{name}: summarize"] = trace(lambda p=program, s=states: summarize(p, s))
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
