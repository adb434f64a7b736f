"""The plain alternatives: the in-repo NumPy reference and a careful plain-Python loop."""

from __future__ import annotations

import math
import random
import time

import numpy as np

from pgexplore.speed import reference
from pgexplore.speed.common import _peak_mb, _row


def reference_reinforce(succ, cdf, r, terminal, gamma: float, runs: int, episodes: int,
                        horizon: int, workload: str, alpha: float = 50.0, seed: int = 0) -> dict:
    """The NumPy reference: Algorithm 1 with REINFORCE, uniform resets, practical steps.

    succ, cdf: (S, A, K) successor lists and their float32 CDFs; r (S, A); terminal (S,).
    """
    rng = np.random.default_rng(seed)
    S, A = r.shape
    steps = 0
    t0 = time.perf_counter()
    for _ in range(runs):
        theta = np.zeros((S, A))
        for k in range(episodes):
            z = np.exp(theta - theta.max(axis=1, keepdims=True))
            pi = z / z.sum(axis=1, keepdims=True)
            pi_cdf = np.cumsum(pi, axis=1).astype(np.float32)
            s0 = int(rng.integers(S))
            u = rng.random((2, horizon), dtype=np.float32)
            states, actions, rewards, n, _, _ = reference.rollout(cdf, r, terminal, pi_cdf, s0,
                                                                  u[0], u[1], succ=succ)
            steps += n
            alpha_k = alpha / (np.sqrt(k + 3) * np.log2(k + 3))
            theta += alpha_k * reference.reinforce_gradient(states, actions, rewards, pi, gamma,
                                                            1.0, horizon, 0.0)
    wall = time.perf_counter() - t0
    return _row(workload, runs, episodes, steps, wall, compile_s=0.0, peak_mb=_peak_mb())


def plain_python(succ, cdf, r, terminal, gamma: float, episodes: int, horizon: int,
                 start: int | None, workload: str, alpha: float = 50.0, seed: int = 0,
                 max_seconds: float = 3.0) -> dict:
    """Algorithm 1 with REINFORCE (4.10) in plain Python: reset to ``start`` (None: uniform),
    at most ``horizon`` steps, stop at a terminal state, alpha^k = alpha / (sqrt(k+3) log2(k+3)).
    Timed over at most ``episodes`` episodes or ``max_seconds``, whichever ends first."""
    S, A = len(r), len(r[0])
    succ = [[list(dict.fromkeys(row)) for row in srow] for srow in np.asarray(succ).tolist()]
    cum = [[row[:len(succ[s][a])] for a, row in enumerate(crow)]
           for s, crow in enumerate(np.asarray(cdf, np.float64).tolist())]
    rew = np.asarray(r, np.float64).tolist()
    term = np.asarray(terminal, bool).tolist()
    rand = random.Random(seed).random
    theta = [[0.0] * A for _ in range(S)]
    steps, done = 0, 0
    t0 = time.perf_counter()
    for k in range(episodes):
        s = int(rand() * S) if start is None else start
        path = []
        for _ in range(horizon):
            if term[s]:
                break
            row = theta[s]
            m = max(row)
            e = [math.exp(x - m) for x in row]
            z = sum(e)
            p = [x / z for x in e]
            u, a, acc = rand(), 0, p[0]
            while u >= acc and a < A - 1:
                a += 1
                acc += p[a]
            path.append((s, a, p))
            nxt = succ[s][a]
            if len(nxt) == 1:
                s_next = nxt[0]
            else:
                u, c, i = rand(), cum[s][a], 0
                while u >= c[i] and i < len(nxt) - 1:
                    i += 1
                s_next = nxt[i]
            rw = rew[s][a]
            path[-1] = (s, a, p, rw)
            s = s_next
        steps += len(path)
        step = alpha / (math.sqrt(k + 3.0) * math.log2(k + 3.0))
        G = 0.0
        for t in range(len(path) - 1, -1, -1):
            s_t, a_t, p, rw = path[t]
            G = rw + gamma * G
            w = step * gamma**t * (1.0 - gamma) * G
            if w:
                row = theta[s_t]
                for b in range(A):
                    row[b] -= w * p[b]
                row[a_t] += w
        done += 1
        if time.perf_counter() - t0 > max_seconds:
            break
    wall = time.perf_counter() - t0
    return _row(workload, 1, done, steps, wall, compile_s=0.0, peak_mb=_peak_mb())


def _lists(env, gamma: float):
    """(succ, cdf, r, terminal, gamma) of the engine's tables, as NumPy for the reference."""
    return (np.asarray(env.succ), np.asarray(env.succ_cdf), np.asarray(env.r),
            np.asarray(env.terminal), float(gamma))


def crossroads_lists(depth: int = 20):
    """(succ, cdf, r, terminal, gamma) of crossroads traps for the reference."""
    from pgexplore.mdp.io import load_mdp
    from pgexplore.sampling.tables import env_tables

    m = load_mdp(f"crossroads:depth={depth}")
    return _lists(env_tables(m), m.gamma)
