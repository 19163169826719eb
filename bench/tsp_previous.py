"""The patrol tour solver as it was before its fast path (services/planner/tsp.py and tsp_local.py
at the commit that added this file), kept verbatim but for the imports: the baseline bench_patrol
times in the same run and compares tours and bounds with, and the reference
tests/planner/test_tsp_fast.py checks the fast solver against. Not used by the planner.
"""

from __future__ import annotations

import random
from collections.abc import Sequence

import numpy as np

from services.planner.tsp import Tour, held_karp, tour_cost

__all__ = ["solve_tour", "one_tree_bound", "ils", "local", "neighbours"]

NEIGHBOURS = 10
Matrix = list[list[float]]

def neighbours(d: Matrix, k: int) -> list[list[int]]:
    """Each node's `k` nearest other nodes, nearest first (ties by index)."""
    out = []
    for i, row in enumerate(d):
        ranked = sorted((row[j], j) for j in range(len(d)) if j != i)
        out.append([j for _, j in ranked[:k]])
    return out


class _Search:
    """A cyclic tour with each node's position."""

    def __init__(self, d: Matrix, nbr: list[list[int]], t: list[int]) -> None:
        self.d, self.nbr, self.t = d, nbr, t
        self.n = len(t)
        self.pos = [0] * self.n
        for i, x in enumerate(t):
            self.pos[x] = i

    def _reverse(self, p: int, q: int) -> None:
        """Reverse t[p+1 .. q] (p < q): edges (t[p], t[p+1]) and (t[q], t[q+1]) become (t[p], t[q])
        and (t[p+1], t[q+1])."""
        t, pos = self.t, self.pos
        i, j = p + 1, q
        while i < j:
            t[i], t[j] = t[j], t[i]
            pos[t[i]], pos[t[j]] = i, j
            i += 1
            j -= 1

    def two_opt(self, a: int) -> tuple[int, ...]:
        """The best 2-opt move that gives `a` a nearer tour neighbour; the nodes it touched."""
        d, t, pos, n = self.d, self.t, self.pos, self.n
        i = pos[a]
        da = d[a]
        best, move = -1e-9, None
        touched: tuple[int, ...] = ()
        for step in (1, -1):
            b = t[(i + step) % n]
            dab = da[b]
            for c in self.nbr[a]:
                dac = da[c]
                if dac >= dab:
                    break
                j = pos[c]
                e = t[(j + step) % n]
                if c == b or e == a:
                    continue
                delta = dac + d[b][e] - dab - d[c][e]
                if delta < best:
                    best = delta
                    move = (i, j) if step == 1 else ((i - 1) % n, (j - 1) % n)
                    touched = (a, b, c, e)
        if move is None:
            return ()
        p, q = sorted(move)
        self._reverse(p, q)
        return touched

    def or_opt(self, a: int) -> tuple[int, ...]:
        """Move a segment of 1-3 nodes that starts or ends at `a` between two neighbouring nodes of
        one of its ends, either way round."""
        d, t, pos, n, nbr = self.d, self.t, self.pos, self.n, self.nbr
        i = pos[a]
        best, move = 1e-9, None
        for length in (1, 2, 3):
            if length > n - 3:
                break
            for first in ((i,) if length == 1 else (i, i - length + 1)):
                if length == 1:
                    inside: tuple[int, ...] = (a,)
                else:
                    inside = tuple(t[(first + k) % n] for k in range(length))
                s0, s1 = inside[0], inside[-1]
                p, q = t[first - 1], t[(first + length) % n]
                dp = d[p]
                gain = dp[s0] + d[s1][q] - dp[q]
                if gain <= best:
                    continue
                d0, d1 = d[s0], d[s1]
                for end, dend in ((s0, d0), (s1, d1)) if length > 1 else ((s0, d0),):
                    for u in nbr[end]:
                        if dend[u] >= gain:
                            break
                        if u in inside:
                            continue
                        ju = pos[u]
                        du = d[u]
                        for w in (t[(ju + 1) % n], t[ju - 1]):
                            if w in inside or (u == p and w == q) or (u == q and w == p):
                                continue
                            duw = du[w]
                            fwd = gain - (du[s0] + d1[w] - duw)
                            rev = gain - (du[s1] + d0[w] - duw)
                            if fwd > best:
                                best, move = fwd, (first, length, u, w, False)
                            if rev > best:
                                best, move = rev, (first, length, u, w, True)
        if move is None:
            return ()
        first, length, u, w, flip = move
        seg = [t[(first + k) % n] for k in range(length)]
        rest = [t[(first + length + k) % n] for k in range(n - length)]
        k = rest.index(u)
        if rest[(k + 1) % len(rest)] != w:  # insert between w and u: u is after w
            k = (k - 1) % len(rest)
            # the pair in rest order is (w, u); u plays the second place: swap the orientation
            flip = not flip
        ins = seg[::-1] if flip else seg
        t[:] = rest[:k + 1] + ins + rest[k + 1:]
        for idx, x in enumerate(t):
            pos[x] = idx
        return (seg[0], seg[-1], u, w, rest[0], rest[-1])


def local(d: Matrix, nbr: list[list[int]], t: list[int], active: Sequence[int] | None = None) -> list[int]:
    """`t` improved in place to a local optimum, checking `active` nodes first (all when None)."""
    s = _Search(d, nbr, t)
    queue = list(active if active is not None else t)
    queued = set(queue)
    guard = 50 * len(t) * len(t)
    while queue and guard > 0:
        guard -= 1
        a = queue.pop()
        queued.discard(a)
        for x in s.two_opt(a) or s.or_opt(a):
            if x not in queued:
                queued.add(x)
                queue.append(x)
    return s.t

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


def ils(d: list[list[float]], rng: random.Random, kicks: int) -> list[int]:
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
    cyc = ils(dl, rng, kicks)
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
