"""What the test modules share (they import from here, never from each other): plain
reference computations, small MDPs, the isolated Ray cluster of the Ray tests, and headless
Chromium's view of a page."""

import html
import json
import os
import re
import shutil
import subprocess

import jax.numpy as jnp
import numpy as np
import pytest

from pgexplore.envs import random_mdp
from pgexplore.mdp import FiniteMDP


def q_star(mdp, sweeps: int = 3000) -> np.ndarray:
    """Unnormalized Q* by plain value iteration over Python floats (independent of
    pgexplore.exact)."""
    S, A, g = mdp.n_states, mdp.n_actions, mdp.gamma
    P, r = mdp.P.tolist(), mdp.r.tolist()
    V = [0.0] * S
    for _ in range(sweeps):
        Q = [[r[s][a] + g * sum(P[s][a][t] * V[t] for t in range(S)) for a in range(A)]
             for s in range(S)]
        V = [max(row) for row in Q]
    return np.array(Q)


def terminating_mdp(seed=0, S=6, A=3, p_end=0.25):
    """A random MDP whose last state is terminal and reached with probability p_end per step."""
    base = random_mdp(n_states=S, n_actions=A, seed=seed, gamma=0.9)
    P = (1 - p_end) * base.P
    P[:, :, S - 1] += p_end
    start = np.full(S, 1.0 / (S - 1))
    start[-1] = 0
    return FiniteMDP(P, base.r, start=start, gamma=0.9, terminal=[S - 1], name="terminating")


def random_theta(seed, S, A, scale=1.0):
    return jnp.asarray(np.random.default_rng(seed).normal(size=(S, A)) * scale, jnp.float32)


def ray_prelude(port: int) -> str:
    """The start of a bash script run by ``isolated``: loopback up, a one-CPU Ray head on
    127.0.0.1:``port`` with its own temp dir, stopped on exit. The script runs in its own
    network and PID namespaces, so ``ray stop --force`` sees (and stops) only this cluster, not
    a Ray cluster the user runs beside the suite."""
    return f"""
set -e
ip link set lo up
export RAY_USAGE_STATS_ENABLED=0 RAY_AUTH_MODE=disabled
RAY_TMP=$(mktemp -d /tmp/pgx-ray.XXXXXX)
ray start --head --node-ip-address=127.0.0.1 --port={port} --include-dashboard=false \\
    --num-cpus=1 --disable-usage-stats --temp-dir="$RAY_TMP" >/dev/null 2>&1
trap 'ray stop --force >/dev/null 2>&1 || true; rm -rf "$RAY_TMP"' EXIT
"""


def isolated(script: str) -> list[str]:
    """The argv that runs ``script`` in new network and PID namespaces (loopback only; /proc
    remounted, so the script's processes are the only ones it can see or signal)."""
    return ["unshare", "--net", "--pid", "--fork", "--mount-proc", "bash", "-c", script]


def can_isolate():
    return (shutil.which("unshare") and shutil.which("ip") and os.geteuid() == 0
            and shutil.which("ray"))


def random_policy(rng: np.random.Generator, S: int, A: int) -> np.ndarray:
    return rng.dirichlet(np.ones(A), size=S)



def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


def loaded_images(page, tmp_path, probe: str | None = None):
    """[name, natural width, natural height, complete] of every image of ``page`` after
    loading it in headless Chromium (the page's PROBE script), in a 1440 x 900 window; skips
    without Chromium. ``probe``: also the JSON the page wrote into that body attribute
    (returns both)."""
    exe = _chromium()
    if exe is None:
        pytest.skip("Chromium is not installed (Debian: apt-get install chromium); page not opened")
    proc = subprocess.run(
        [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000",
         "--window-size=1440,900", "--dump-dom",
         page.as_uri()], capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    m = re.search(r'data-figures="([^"]*)"', proc.stdout)
    assert m, "the page's load probe did not run"
    sizes = json.loads(html.unescape(m.group(1)))
    if probe is None:
        return sizes
    m = re.search(rf'{probe}="([^"]*)"', proc.stdout)
    assert m, f"the page's {probe} probe did not run"
    return sizes, json.loads(html.unescape(m.group(1)))
