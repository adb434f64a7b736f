"""Whether a refactor left the compiled engine as it was: prints, per configuration, a hash of
XLA's optimized program for one chunk (instruction names, metadata and source locations
removed), as JSON. Run it under each tree and compare the two outputs:

    PYTHONPATH=OLD/src python benchmarks/same_program.py > old.json
    PYTHONPATH=NEW/src python benchmarks/same_program.py > new.json
    diff old.json new.json   # no output: the same programs

Equal hashes mean the same instructions in the same order, so the same run time and the same
bits; the compile time may still differ with the input program's op order.
"""

from __future__ import annotations

import hashlib
import json
import re

CASES = {
    "explore": dict(mdp="crossroads:depth=20", algorithm="explore", runs=100, episodes=4000),
    "explore-pool": dict(mdp="riverswim", algorithm="explore", runs=4, episodes=1500, explore_steps=3,
                         estimate_episodes=20, ensemble_pool=2, explore_step_rule="rms-state"),
    "explore-theory": dict(mdp="crossroads:depth=5", algorithm="explore", runs=4, episodes=1500,
                           explore_steps=3, estimate_episodes=20, preset="theory"),
    "pcpg": dict(mdp="crossroads:depth=5", algorithm="pcpg", runs=4, episodes=1500, explore_steps=3,
                 estimate_episodes=20),
    "pg": dict(mdp="crossroads:depth=20", algorithm="pg", runs=100, episodes=2000),
    "rlsvi": dict(mdp="deepsea:size=100", algorithm="rlsvi", runs=10, episodes=50, metrics=False),
    "psrl": dict(mdp="deepsea:size=50", algorithm="psrl", runs=10, episodes=50, metrics=False),
    "optimistic-npg": dict(mdp="deepsea:size=50", algorithm="optimistic-npg", runs=10, episodes=50,
                           metrics=False),
    "random": dict(mdp="crossroads:depth=5", algorithm="random", runs=4, episodes=100),
}


def normalized(hlo: str) -> str:
    """The optimized HLO text without metadata and the stack-frame tables, each instruction or
    computation name replaced by its order of first appearance (%add.835 -> %v12), so that
    the wiring between instructions is kept and their numbering is not."""
    lines, names = [], {}
    for line in hlo.splitlines():
        if (re.match(r'^\s*\d+ ["{]', line)
                or re.match(r"^(FileNames|FunctionNames|FileLocations|StackFrames)", line)):
            continue
        line = re.sub(r", metadata=\{[^}]*\}", "", line)
        lines.append(re.sub(r"%[\w.\-]+",
                            lambda m: names.setdefault(m.group(), f"%v{len(names)}"), line))
    return "\n".join(lines)


def main() -> None:
    from pgexplore import runtime

    runtime.configure()
    from pgexplore.algorithms import RunConfig, prepare
    from pgexplore.engine.driver import chunk_rows, initial_states
    from pgexplore.engine.placement import chunk_program, run_keys, run_mesh

    out = {}
    for name, case in CASES.items():
        config = RunConfig(**case)
        program = prepare(config)
        states = initial_states(program, config.runs)
        keys = run_keys(config.seed, range(config.runs))
        rows, episodes = chunk_rows(program, 0, min(config.checkpoint_every, program.schedule.episodes))
        lowered = chunk_program(program.static, run_mesh(config.runs)).lower(
            program.params, states, keys, rows, episodes)
        out[name] = hashlib.sha256(normalized(lowered.compile().as_text()).encode()).hexdigest()[:16]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
