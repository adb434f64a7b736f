"""Exact records of Algorithm 5's exploration, computed on the host from a finished run.

For each run and exploration step n (Algorithms 4 and 5, section 5.2), in float64:
- ``d_exact[n]``: d^{pi~^n}_{s0} = the mean over the members pi^0..pi^n of their visitations
  (5.19), each member the mean over its kept iterates (Alg 5 line 15);
- ``mu_exact[n]`` = (1 - q) delta_s0 + q d^{pi~^n}, the simulated reset of the inner problem;
- ``K_size[n]`` (estimated, what the run used) and ``K_exact_size[n]`` (the same threshold
  beta_n on the exact d^{pi~^n});
- ``inner_ratio[n]`` = V^{pi^{n+1}}_{M^n}(mu^n) / V*_{M^n}(mu^n), M^n the MDP with reward
  1{K^n} (the run's estimated K^n), pi^{n+1} the step's member (its value is the mean of its
  iterates' values): 1 when the inner problem is solved, (5.22);
- ``frontier[n]``: the least BFS depth (steps from the start) of a state in K^n;
- ``deep_mass[n]``: the exact mass d^{pi~^n} puts on the deepest third of the states
  (BFS depth at least floor(2/3 of the largest depth), terminal states left out).
Steps a run did not take (it ended its exploration at an empty K^n) are NaN, and the
visitation stays that of its last ensemble. ``cover_deep_mass`` is the deep mass of the
final cover pi~ that the last stage resets from, ``cover_min`` the least visitation it gives
a reachable non-terminal state. With a bounded pool of members (``pooled``) the members that
were replaced are gone, so the per-step records are NaN; the final cover's are kept.
"""

from __future__ import annotations

import numpy as np

from pgexplore.exact import control
from pgexplore.exact.solver import solver
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP


def bfs_depth(mdp: FiniteMDP | SparseMDP) -> np.ndarray:
    """Fewest steps from the start distribution's support to each state (inf: unreachable),
    a search on the successor lists' graph."""
    graph = control.transition_graph(*solver(mdp).successors())  # (S, S): s -> s' by some action
    depth = np.full(mdp.n_states, np.inf)
    frontier = np.flatnonzero(np.asarray(mdp.start) > 0)
    depth[frontier] = 0
    d = 0
    while frontier.size:
        d += 1
        nxt = np.flatnonzero((np.asarray(graph[frontier].sum(axis=0)).reshape(-1) > 0)
                             & np.isinf(depth))
        depth[nxt] = d
        frontier = nxt
    return depth


def deep_states(mdp: FiniteMDP, depth: np.ndarray) -> np.ndarray:
    """Mask of the deepest third: non-terminal, BFS depth (``bfs_depth``) >= floor(2/3 of the
    largest)."""
    finite = np.isfinite(depth) & ~mdp.terminal
    top = depth[finite].max() if finite.any() else 0
    return finite & (depth >= np.floor(2 * top / 3))


def exploration_records(mdp: FiniteMDP, gamma: float, ensemble: np.ndarray, members: np.ndarray,
                        k_hist: np.ndarray, dhat: np.ndarray, visit_prob: float,
                        beta: float, pooled: bool = False, bonus: float | None = None) -> dict:
    """The records above for R runs: ``ensemble`` (R, N + 1, E, S, A), ``members`` (R,) the
    members each run's pi~ holds, ``k_hist`` / ``dhat`` (R, N, S) the estimated K^n and
    d-hat; ``beta`` the threshold constant (beta_n = beta / |pi~^n|). With ``bonus`` (PC-PG)
    the inner MDP M^n has reward r + bonus 1{K^n} and the inner ratio is taken on it."""
    R, N1, E, S, A = ensemble.shape
    N = N1 - 1
    start = np.asarray(mdp.start, np.float64)
    depth = bfs_depth(mdp)
    deep = deep_states(mdp, depth)
    nan = np.full((R, N), np.nan)
    out = {k: nan.copy() for k in ("inner_ratio", "frontier", "deep_mass", "K_exact_size")}
    d_exact = np.full((R, N, S), np.nan) if pooled else np.zeros((R, N, S))
    cover, cover_min = np.zeros(R), np.zeros(R)
    reachable = np.isfinite(depth) & ~mdp.terminal
    sol = solver(mdp)  # batched dense solves when small, a sparse LU per policy beyond
    for r in range(R):
        m = int(members[r])
        pis = ensemble[r, :m].reshape(m * E, S, A)
        pis = pis / pis.sum(axis=-1, keepdims=True)
        d_iter = sol.visitations(pis, gamma, start[None])[:, 0].reshape(m, E, S)
        d_member = d_iter.mean(axis=1)  # (m, S): d^{pi^j}, the mean over its iterates
        cover[r] = d_member.mean(axis=0)[deep].sum()
        cover_min[r] = d_member.mean(axis=0)[reachable].min()
        if pooled:
            continue
        for n in range(N):
            size = min(n + 1, m)  # |pi~^n|: the members the run had at step n
            d_n = d_member[:size].mean(axis=0)
            d_exact[r, n] = d_n
            if n >= m:  # the run ended its exploration before step n
                continue
            out["deep_mass"][r, n] = d_n[deep].sum()
            out["K_exact_size"][r, n] = ((d_n <= beta / size) & ~mdp.terminal).sum()
            K = k_hist[r, n].astype(bool)
            if K.any():
                out["frontier"][r, n] = depth[K].min()
            if not K.any() or n + 1 >= m:
                continue
            mu = (1 - visit_prob) * start + visit_prob * d_n
            reward = np.broadcast_to(K[:, None].astype(float), (S, A))
            if bonus is not None:
                reward = mdp.r + bonus * reward
            V = sol.with_reward(np.array(reward)).optimal(gamma)[0]
            v_star = float(mu @ V)
            pis_n = ensemble[r, n + 1] / ensemble[r, n + 1].sum(-1, keepdims=True)
            d_mu = sol.visitations(pis_n, gamma, mu[None])[:, 0]  # (E, S)
            # V_{M^n}(mu) = sum_s d_mu(s) sum_a pi(a|s) r^n(s, a): d_mu(K^n) for 1{K^n}, (5.22)
            value = float(np.einsum("es,esa,sa->e", d_mu, pis_n, reward).mean())
            out["inner_ratio"][r, n] = value / v_star if v_star > 0 else np.nan
    return {"dhat": np.asarray(dhat).tolist(), "K_size": np.asarray(k_hist).sum(axis=-1).tolist(),
            "d_exact": d_exact.tolist(),
            "mu_exact": ((1 - visit_prob) * start + visit_prob * d_exact).tolist(),
            "members": np.asarray(members).tolist(),
            "cover_deep_mass": cover.tolist(), "cover_min": cover_min.tolist(),
            **{k: v.tolist() for k, v in out.items()}}
