"""Tours for patrols over a symmetric cost matrix; node 0 is where the robot starts.

`closed=True` returns to node 0; `closed=False` is a path from node 0 ending anywhere, solved as
a tour through an extra node joined to node 0 at cost 0 and to every other node at a cost `big`
larger than any path (so an optimal tour uses the 0-edge and exactly one `big` edge).
Exact: Held-Karp dynamic programming, vectorised with numpy, up to `exact_limit` nodes besides
the start. Larger: nearest-neighbour starts, 2-opt and Or-opt over neighbour lists
(`tsp_local.py`), and seeded double-bridge kicks (iterated local search; the RNG is injected),
with a Held-Karp 1-tree lower bound improved by subgradient steps, so the gap is known.
On the paper's patrol (40 places) this finds the optimum that an exact circuit search confirms;
established solvers on the same matrix (LKH through elkai, OR-Tools routing, fast-tsp) found the
same tour or a longer one, none with a bound, so none is a dependency.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .tsp_local import local, neighbours

__all__ = ["Tour", "solve_tour", "held_karp", "one_tree_bound", "tour_cost"]

NEIGHBOURS = 10  # nearest others each node's moves are tried towards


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


def _nearest(d: list[list[float]], first: int, rng: random.Random | None) -> list[int]:
    n = len(d)
    t, left = [first], set(range(n)) - {first}
    while left:
        u = t[-1]
        ranked = sorted(left, key=lambda v: (d[u][v], v))
        v = ranked[rng.randrange(min(2, len(ranked)))] if rng else ranked[0]
        t.append(v)
        left.discard(v)
    return t


def _ils(d: list[list[float]], rng: random.Random, kicks: int) -> list[int]:
    """Nearest-neighbour starts to local optima, then double-bridge kicks from the best; each kick's
    local search starts at the eight nodes the kick touched."""
    n = len(d)
    nbr = neighbours(d, min(NEIGHBOURS, n - 1))
    best = local(d, nbr, _nearest(d, 0, None))
    best_c = _cycle_cost(d, best)
    for s in range(1, 3):
        t = local(d, nbr, _nearest(d, rng.randrange(n), rng if s > 1 else None))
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


def _one_tree(d: list[list[float]], pi: list[float]) -> tuple[float, list[int]]:
    """Cost and degrees of the minimum 1-tree under penalties `pi` (edge i-j costs
    d[i][j] + pi[i] + pi[j]): Prim's MST of nodes 1.. plus node 0's two cheapest edges."""
    n = len(d)
    deg = [0] * n
    row, p1 = d[1], pi[1]
    best = [row[j] + pi[j] + p1 for j in range(n)]
    link = [1] * n
    left = list(range(2, n))
    total = 0.0
    while left:
        k = min(left, key=best.__getitem__)
        total += best[k]
        deg[k] += 1
        deg[link[k]] += 1
        left.remove(k)
        row, pk = d[k], pi[k]
        for j in left:
            c = row[j] + pi[j] + pk
            if c < best[j]:
                best[j] = c
                link[j] = k
    row, p0 = d[0], pi[0]
    two = sorted(range(1, n), key=lambda j: (row[j] + pi[j], j))[:2]
    for j in two:
        total += row[j] + pi[j] + p0
        deg[j] += 1
    deg[0] = 2
    return total, deg


def _ascent(d: list[list[float]], upper: float, iterations: int, pi: list[float], lam: float,
            smooth: bool) -> tuple[float, list[float]]:
    """Subgradient ascent from penalties `pi`: the best bound and its penalties."""
    best, best_pi, stale = -float("inf"), pi, 0
    last: list[float] | None = None
    for _ in range(iterations):
        cost, deg = _one_tree(d, pi)
        bound = cost - 2.0 * sum(pi)
        if bound > best + 1e-9:
            best, best_pi, stale = bound, pi, 0
        else:
            stale += 1
            if stale >= 5:
                lam, stale = lam / 2.0, 0
        if all(x == 2 for x in deg) or lam < 1e-6 or upper - bound <= 1e-9:
            break  # the 1-tree is a tour (so the bound is its length), or no step is left
        g = [float(x - 2) for x in deg]
        if smooth and last is not None:
            g = [0.5 * x + 0.5 * y for x, y in zip(g, last, strict=True)]
        last = g
        norm = sum(x * x for x in g)
        if norm == 0.0:
            break
        step = lam * (upper - bound) / norm
        pi = [p + step * x for p, x in zip(pi, g, strict=True)]
    return best, best_pi


def one_tree_bound(d: Sequence[Sequence[float]], upper: float, iterations: int = 100) -> float:
    """Held-Karp lower bound of the tour length (Held and Karp 1971): subgradient ascent on the
    1-tree with Volgenant-Jonker's smoothed direction (half the last step's), the step halved after
    five steps without a better bound; when that ends within 0.1 % of `upper`, plain steps from
    its best penalties try to close the gap (which proves the tour optimal)."""
    n = len(d)
    if n <= 3:
        return upper
    dl = [list(map(float, r)) for r in d]
    best, pi = _ascent(dl, upper, iterations, [0.0] * n, 1.0, True)
    if 1e-9 < upper - best <= 1e-3 * upper:
        best = max(best, _ascent(dl, upper, iterations, pi, 0.5, False)[0])
    return min(float(best), upper)


def solve_tour(d_in: Sequence[Sequence[float]], closed: bool, rng: random.Random, *,
               exact_limit: int = 13, kicks: int = 100) -> Tour:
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
    lb = one_tree_bound(dl, cost)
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
