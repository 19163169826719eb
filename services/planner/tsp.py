"""Tours for patrols over a symmetric cost matrix; node 0 is where the robot starts.

`closed=True` returns to node 0; `closed=False` is a path from node 0 ending anywhere, solved as
a tour through an extra node joined to node 0 at cost 0 and to every other node at a cost `big`
larger than any path (so an optimal tour uses the 0-edge and exactly one `big` edge).
Exact: Held-Karp dynamic programming, vectorised with numpy, up to `exact_limit` nodes besides
the start. Larger: nearest-neighbour starts, 2-opt and Or-opt, and seeded double-bridge kicks
(iterated local search; the RNG is injected), with a Held-Karp 1-tree lower bound improved by
subgradient steps, so the gap is known.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Tour", "solve_tour", "held_karp", "one_tree_bound", "tour_cost"]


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


def _try_two_opt(d: list[list[float]], t: list[int], a: int) -> tuple[int, ...]:
    """Best 2-opt move on an edge at `a` (to its successor or predecessor); the touched nodes."""
    n = len(t)
    i = t.index(a)
    best = (-1e-9, -1, -1)
    for side in (0, -1):  # edge (t[i], t[i+1]) or (t[i-1], t[i])
        x = (i + side) % n
        u, v = t[x], t[(x + 1) % n]
        duv = d[u][v]
        for y in range(n):
            if y == x or (y + 1) % n == x or (x + 1) % n == y:
                continue
            c, e = t[y], t[(y + 1) % n]
            delta = d[u][c] + d[v][e] - duv - d[c][e]
            if delta < best[0]:
                best = (delta, x, y)
    if best[1] < 0:
        return ()
    x, y = sorted(best[1:])
    touched = (t[x], t[(x + 1) % n], t[y], t[(y + 1) % n])
    t[x + 1:y + 1] = reversed(t[x + 1:y + 1])
    return touched


def _try_or_opt(d: list[list[float]], t: list[int], a: int) -> tuple[int, ...]:
    """Best move of a segment of 1-3 nodes starting at `a` elsewhere (either way round)."""
    n = len(t)
    i = t.index(a)
    r = t[i - 1:] + t[:i - 1] if i else t[-1:] + t[:-1]  # r[0] is a's predecessor, r[1] is a
    best = (1e-9, 0, 0, False)
    for length in (1, 2, 3):
        if length > n - 3:
            break
        p, s0, s1, q = r[0], r[1], r[length], r[length + 1]
        gain = d[p][s0] + d[s1][q] - d[p][q]
        if gain <= best[0]:
            continue
        rest = [p] + r[length + 1:]
        for k in range(1, len(rest)):
            u, w = rest[k], rest[(k + 1) % len(rest)]
            duw = d[u][w]
            fwd = gain - (d[u][s0] + d[s1][w] - duw)
            rev = gain - (d[u][s1] + d[s0][w] - duw)
            if fwd > best[0]:
                best = (fwd, length, k, False)
            if rev > best[0]:
                best = (rev, length, k, True)
    if not best[1]:
        return ()
    _, length, k, flip = best
    seg = r[1:length + 1]
    rest = [r[0]] + r[length + 1:]
    t[:] = rest[:k + 1] + (seg[::-1] if flip else seg) + rest[k + 1:]
    return (r[0], r[length + 1], seg[0], seg[-1], rest[k], rest[(k + 1) % len(rest)])


def _local(d: list[list[float]], t: list[int], active: Sequence[int] | None = None) -> list[int]:
    """2-opt and Or-opt to a local optimum, re-checking only nodes near a change (don't-look bits)."""
    queue = list(active if active is not None else t)
    queued = set(queue)
    guard = 50 * len(t) * len(t)
    while queue and guard > 0:
        guard -= 1
        a = queue.pop()
        queued.discard(a)
        touched = _try_two_opt(d, t, a) or _try_or_opt(d, t, a)
        for x in touched:
            if x not in queued:
                queued.add(x)
                queue.append(x)
    return t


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
    best = _local(d, _nearest(d, 0, None))
    best_c = _cycle_cost(d, best)
    for s in range(1, 4):
        t = _local(d, _nearest(d, rng.randrange(len(d)), rng if s > 1 else None))
        if (c := _cycle_cost(d, t)) < best_c - 1e-9:
            best, best_c = t, c
    cur, cur_c = best[:], best_c
    n = len(d)
    for _ in range(kicks if n >= 8 else 0):
        a, b, c = sorted(rng.sample(range(1, n), 3))
        kicked = cur[:a] + cur[b:c] + cur[a:b] + cur[c:]
        ends = {cur[a - 1], cur[a], cur[b - 1], cur[b], cur[c - 1], cur[c % n]}
        t = _local(d, kicked, sorted(ends))
        tc = _cycle_cost(d, t)
        if tc < cur_c - 1e-9:
            cur, cur_c = t, tc
            if tc < best_c - 1e-9:
                best, best_c = t[:], tc
    return best


def _mst_one_tree(d: np.ndarray) -> tuple[float, np.ndarray]:
    """Cost and degrees of the minimum 1-tree: an MST of nodes 1.. plus node 0's two cheapest edges."""
    n = d.shape[0]
    deg = np.zeros(n, dtype=np.int64)
    if n < 3:
        return float(d[0, 1:].sum() * 2), deg + 2
    sub = d[1:, 1:]
    m = n - 1
    in_tree = np.zeros(m, dtype=bool)
    in_tree[0] = True
    best = sub[0].copy()
    link = np.zeros(m, dtype=np.int64)
    total = 0.0
    for _ in range(m - 1):
        cand = np.where(in_tree, np.inf, best)
        v = int(cand.argmin())
        total += float(cand[v])
        deg[v + 1] += 1
        deg[link[v] + 1] += 1
        in_tree[v] = True
        closer = sub[v] < best
        best = np.where(closer, sub[v], best)
        link = np.where(closer, v, link)
    two = np.argsort(d[0, 1:], kind="stable")[:2]
    total += float(d[0, 1:][two].sum())
    deg[0] = 2
    deg[two + 1] += 1
    return total, deg


def one_tree_bound(d: np.ndarray, upper: float, iterations: int = 100) -> float:
    """Held-Karp lower bound of the tour length (Held and Karp 1971, Volgenant-Jonker steps)."""
    n = d.shape[0]
    if n <= 3:
        return upper
    pi = np.zeros(n)
    best, lam, stale = -np.inf, 2.0, 0
    for _ in range(iterations):
        cost, deg = _mst_one_tree(d + pi[:, None] + pi[None, :])
        bound = cost - 2.0 * float(pi.sum())
        if bound > best + 1e-9:
            best, stale = bound, 0
        else:
            stale += 1
            if stale >= 10:
                lam, stale = lam / 2.0, 0
        g = (deg - 2).astype(float)
        norm = float(g @ g)
        if norm == 0.0 or lam < 1e-6 or upper - bound <= 1e-9:
            break
        pi = pi + lam * (upper - bound) / norm * g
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
    lb = one_tree_bound(d, cost)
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
