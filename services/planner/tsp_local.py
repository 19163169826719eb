"""2-opt and Or-opt to a local optimum over neighbour lists, for `tsp.solve_tour`.

Each node keeps its `k` nearest others; a move is tried only towards them (a shorter edge is
where a gain can start), and nodes near a change are re-checked (don't-look bits), so a pass
costs O(n k) instead of O(n^2). Positions are kept beside the tour, so no move searches it.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Matrix = list[list[float]]


__all__ = ["neighbours", "local"]


def neighbours(d: Matrix, k: int) -> list[list[int]]:
    """Each node's `k` nearest other nodes, nearest first (ties by index: a stable sort, with the
    node itself first and dropped)."""
    a = np.array(d, dtype=float)
    np.fill_diagonal(a, -np.inf)
    return np.argsort(a, axis=1, kind="stable")[:, 1:k + 1].tolist()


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
        one of its ends, either way round. A node is inside the segment when its offset from the
        segment's first position is below the length (no tuple of the segment is built)."""
        d, t, pos, n, nbr = self.d, self.t, self.pos, self.n, self.nbr
        i = pos[a]
        best, move = 1e-9, None
        for length in (1, 2, 3):
            if length > n - 3:
                break
            for first in ((i,) if length == 1 else (i, i - length + 1)):
                s0, s1 = t[first % n], t[(first + length - 1) % n]
                p, q = t[first - 1], t[(first + length) % n]
                dp = d[p]
                d0, d1 = d[s0], d[s1]
                gain = dp[s0] + d1[q] - dp[q]
                if gain <= best:
                    continue
                for end, dend in ((s0, d0), (s1, d1)) if length > 1 else ((s0, d0),):
                    for u in nbr[end]:
                        if dend[u] >= gain:
                            break
                        ju = pos[u]
                        if (ju - first) % n < length:
                            continue
                        du = d[u]
                        for w in (t[(ju + 1) % n], t[ju - 1]):
                            if (pos[w] - first) % n < length or (u == p and w == q) or (u == q and w == p):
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
