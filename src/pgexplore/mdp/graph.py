"""The transition graph of Definition 1.10 as Graphviz DOT, rendered with Graphviz's ``dot``.

State nodes are open circles (terminal states double circles), action nodes small filled
circles, one per (s, a); an edge joins each state to its action nodes, and each action node
to every s' with P(s'|s, a) > 0, labelled with the probability and the reward r(s, a).
Terminal states' self-loops are left out, as in Figure 1.9.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from pgexplore.errors import InvalidArgumentError
from pgexplore.mdp.finite import FiniteMDP


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _num(x: float) -> str:
    return f"{x:.3g}"


def to_dot(mdp: FiniteMDP, rankdir: str = "LR") -> str:
    """Return the transition graph of ``mdp`` as a DOT document."""
    lines = [f"digraph {_quote(mdp.name)} {{", f"  rankdir={rankdir};",
             '  node [fontname="Helvetica", fontsize=16]; edge [fontname="Helvetica", fontsize=14];']
    from pgexplore.exact.solver import solver

    succ, prob = solver(mdp).successors()  # the edges of each (s, a), dense or lists alike
    names = getattr(mdp, "state_names", None) or [str(s) for s in range(mdp.n_states)]
    actions = getattr(mdp, "action_names", None) or [str(a) for a in range(mdp.n_actions)]
    for s, name in enumerate(names):
        shape = "doublecircle" if mdp.terminal[s] else "circle"
        lines.append(f"  s{s} [label={_quote(name)}, shape={shape}];")
    for s in range(mdp.n_states):
        if mdp.terminal[s]:
            continue
        for a, aname in enumerate(actions):
            node = f"s{s}_a{a}"
            lines.append(f'  {node} [label="", xlabel={_quote(aname)}, shape=point, width=0.12];')
            lines.append(f"  s{s} -> {node} [arrowhead=none];")
            for s2, p in zip(succ[s, a], prob[s, a], strict=True):
                if p <= 0:
                    continue
                label = f"p={_num(p)}, r={_num(mdp.r[s, a])}"
                lines.append(f"  {node} -> s{s2} [label={_quote(label)}];")
    lines.append("}")
    return "\n".join(lines) + "\n"


# A drawing of more states than this is unreadable (and slow for Graphviz): ``write_graph``
# draws it only when asked (``max_states``); a .dot file is written at any size.
READABLE_STATES = 200


def write_graph(mdp: FiniteMDP, path: str | os.PathLike, max_states: int = READABLE_STATES) -> Path:
    """Write the graph to ``path``: ``.dot`` as text, ``.svg``/``.png``/``.pdf`` through dot
    (refused beyond ``max_states`` states, naming the way to draw it anyway)."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in ("dot", "gv", "svg", "png", "pdf"):
        raise InvalidArgumentError(f"cannot write a graph to {path}: use .dot, .svg, .png or .pdf")
    if fmt not in ("dot", "gv") and mdp.n_states > max_states:
        raise InvalidArgumentError(
            f"{mdp.name!r} has {mdp.n_states:,} states: a drawing of more than {max_states} is "
            f"unreadable; --max-states {mdp.n_states} draws it anyway, or write a .dot file")
    dot_text = to_dot(mdp)
    tmp = path.with_name(f".{path.name}.tmp")
    if fmt in ("dot", "gv"):
        tmp.write_text(dot_text, encoding="utf-8")
    else:
        exe = shutil.which("dot")
        if exe is None:
            raise InvalidArgumentError(
                "rendering to ." + fmt + " needs Graphviz's 'dot' program (Debian: apt-get install "
                "graphviz); writing a .dot file works without it"
            )
        proc = subprocess.run([exe, f"-T{fmt}", "-o", str(tmp)], input=dot_text.encode(),
                              capture_output=True, timeout=300, check=False)
        if proc.returncode != 0:
            raise InvalidArgumentError(f"dot failed: {proc.stderr.decode(errors='replace')[:500]}")
    os.replace(tmp, path)
    return path
