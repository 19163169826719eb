"""Tours for patrols over a symmetric cost matrix; node 0 is where the robot starts.

`closed=True` returns to node 0; `closed=False` is a path from node 0 ending anywhere, solved as
a tour through an extra node joined to node 0 at cost 0 and to every other node at a cost `big`
larger than any path (so an optimal tour uses the 0-edge and exactly one `big` edge).
Exact: Held-Karp dynamic programming, vectorised with numpy, up to `exact_limit` nodes besides
the start. Larger: Clarke-Wright savings tours from three hubs and a nearest-neighbour tour, each
to a local optimum of 2-opt and Or-opt over neighbour lists (`tsp_local.py`), then seeded
double-bridge kicks from the best (iterated local search; the RNG is injected), with a Held-Karp
1-tree lower bound improved by subgradient steps (`tsp_bound.py`), so the gap is known. Savings
starts suit patrols' road metrics: on the paper map's 40 patrols (its 40 places, and each less
one) most reach, with no kick, the tour that 100 kicks from nearest-neighbour starts found.
On the paper's patrol (40 places) this finds the optimum that an exact circuit search confirms;
established solvers on the same matrix (LKH through elkai, OR-Tools routing, fast-tsp) found the
same tour or a longer one, none with a bound, so none is a dependency.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .tsp_bound import one_tree_bound
from .tsp_local import local, neighbours

__all__ = ["Tour", "solve_tour", "held_karp", "one_tree_bound", "tour_cost"]

NEIGHBOURS = 6  # nearest others each node's moves are tried towards
HUBS = 3  # savings starts, from hubs spread over the node numbers
KICKS = 50  # on bench_patrol's 40 matrices, seeds 0-7: no tour longer than before's (2 at 40 kicks)
BOUND_STEPS = 100  # subgradient steps, as the previous solver took


@dataclass(frozen=True)
class Tour:
    order: tuple[int, ...]  # starts with 0; for a closed tour the return to 0 is implied
    cost: float
    lower_bound: float
    optimal: bool


def tour_cost(d: Sequence[Sequence[float]], order: Sequence[int], closed: bool) -> float:
    c = sum(d[order[i]][order[i + 1]] for i in range(len(order) - 1))
    return c + (d[order[-1]][order[0]] if closed and len(order) > 1 else 0.0)


def held_karp(d: np.ndarray, closed: bool) -> tuple[tuple[int, ...], float]:
    n = d.shape[0]
    m = n - 1
    if m == 0:
        return (0,), 0.0
    full = (1 << m) - 1
    dp = np.full((1 << m, m), np.inf)
    parent = np.full((1 << m, m), -1, dtype=np.int64)
    inner = d[1:, 1:]
    for j in range(m):
        dp[1 << j, j] = d[0, j + 1]
    masks = np.arange(1 << m, dtype=np.int64)
    pop = np.array([bin(x).count("1") for x in range(1 << m)])
    bits = (masks[:, None] >> np.arange(m)) & 1
    for k in range(1, m):
        layer = masks[pop == k]
        vals = dp[layer]  # (L, m): cost of ending at i
        cand = vals[:, :, None] + inner[None, :, :]  # (L, i, j)
        best_i = cand.argmin(axis=1)
        best = np.take_along_axis(cand, best_i[:, None, :], axis=1)[:, 0, :]
        for j in range(m):
            sel = bits[layer, j] == 0
            new = layer[sel] | (1 << j)
            dp[new, j] = best[sel, j]
            parent[new, j] = best_i[sel, j]
    end = dp[full] + (d[1:, 0] if closed else 0.0)
    j = int(end.argmin())
    cost = float(end[j])
    order = []
    mask = full
    while j >= 0:
        order.append(j + 1)
        pj = int(parent[mask, j])
        mask ^= 1 << j
        j = pj if mask else -1
    return (0, *reversed(order)), cost


def _cycle_cost(d: list[list[float]], t: list[int]) -> float:
    return sum(d[t[i]][t[(i + 1) % len(t)]] for i in range(len(t)))


def _nearest(d: list[list[float]], first: int) -> list[int]:
    """Nearest-neighbour tour from `first` (ties by index)."""
    t, left = [first], [x for x in range(len(d)) if x != first]
    while left:
        row = d[t[-1]]
        v = min(left, key=lambda x: (row[x], x))
        t.append(v)
        left.remove(v)
    return t


def _savings(d: list[list[float]], hub: int) -> list[int]:
    """Clarke-Wright savings tour from `hub`, rotated to start at node 0: pairs in the order of
    what joining them saves against two trips from the hub (d[i][j] - d[hub][i] - d[hub][j],
    smallest first, ties by index) join ends of different paths until one path is left."""
    n = len(d)
    if n <= 3:
        return list(range(n))
    a = np.asarray(d, dtype=float)
    others = np.array([x for x in range(n) if x != hub])
    iu, ju = np.triu_indices(n - 1, 1)
    i, j = others[iu], others[ju]
    order = np.argsort(a[i, j] - a[hub, i] - a[hub, j], kind="stable")
    links: list[list[int]] = [[] for _ in range(n)]
    root = list(range(n))

    def find(x: int) -> int:
        while root[x] != x:
            root[x] = root[root[x]]
            x = root[x]
        return x

    left = n - 2
    for u, v in zip(i[order].tolist(), j[order].tolist(), strict=True):
        if len(links[u]) < 2 and len(links[v]) < 2 and (ru := find(u)) != (rv := find(v)):
            root[ru] = rv
            links[u].append(v)
            links[v].append(u)
            left -= 1
            if not left:
                break
    end = next(x for x in others.tolist() if len(links[x]) < 2)
    t, prev = [hub, end], hub
    while len(t) < n:
        nxt = next(x for x in links[t[-1]] if x != prev)
        prev = t[-1]
        t.append(nxt)
    k = t.index(0)
    return t[k:] + t[:k]


def _ils(d: list[list[float]], rng: random.Random, kicks: int) -> list[int]:
    """Savings and nearest-neighbour starts to local optima, then double-bridge kicks from the best;
    each kick's local search starts at the six nodes the kick touched."""
    n = len(d)
    nbr = neighbours(d, min(NEIGHBOURS, n - 1))
    best, best_c = [0], float("inf")
    for start in [*(_savings(d, (k * n) // HUBS) for k in range(HUBS)), _nearest(d, 0)]:
        t = local(d, nbr, start)
        if (c := _cycle_cost(d, t)) < best_c - 1e-9:
            best, best_c = t, c
    cur, cur_c = best[:], best_c
    for _ in range(kicks if n >= 8 else 0):
        a, b, c = sorted(rng.sample(range(1, n), 3))
        kicked = cur[:a] + cur[b:c] + cur[a:b] + cur[c:]
        ends = {cur[a - 1], cur[a], cur[b - 1], cur[b], cur[c - 1], cur[c % n]}
        t = local(d, nbr, kicked, sorted(ends))
        tc = _cycle_cost(d, t)
        if tc < cur_c - 1e-9:
            cur, cur_c = t, tc
            if tc < best_c - 1e-9:
                best, best_c = t[:], tc
    return best


def solve_tour(d_in: Sequence[Sequence[float]], closed: bool, rng: random.Random, *,
               exact_limit: int = 13, kicks: int = KICKS) -> Tour:
    n0 = len(d_in)
    if n0 <= 1:
        return Tour((0,), 0.0, 0.0, True)
    d = np.array(d_in, dtype=float)
    big = 0.0
    if not closed:
        big = float(d.max()) * n0 + 1.0
        ext = np.full((n0 + 1, n0 + 1), big)
        ext[:n0, :n0] = d
        ext[n0, n0] = 0.0
        ext[0, n0] = ext[n0, 0] = 0.0
        d = ext
    if n0 - 1 <= exact_limit:
        order, cost = held_karp(np.array(d_in, dtype=float), closed)
        return Tour(order, round(cost, 9), round(cost, 9), True)
    dl = d.tolist()
    cyc = _ils(dl, rng, kicks)
    cost = _cycle_cost(dl, cyc)
    lb = one_tree_bound(dl, cost, BOUND_STEPS)
    k = cyc.index(0)
    cyc = cyc[k:] + cyc[:k]
    if not closed:
        if cyc[1] == n0:  # walk the cycle the other way so that the 0-edge to the dummy comes last
            cyc = [0] + cyc[1:][::-1]
        cyc = [x for x in cyc if x != n0]
        cost, lb = cost - big, lb - big
    real = tour_cost(d_in, cyc, closed)
    lb = max(0.0, min(lb, real))
    return Tour(tuple(cyc), round(real, 9), round(lb, 9), real - lb <= 1e-6)
