"""The Held-Karp 1-tree lower bound of a tour's length, for `tsp.solve_tour`.

Subgradient ascent on the 1-tree (Held and Karp 1971) with Volgenant-Jonker's smoothed direction.
Each step's minimum spanning tree comes from scipy's compiled single-linkage clustering: its merge
heights are the tree's edge costs, and a pair is a tree edge exactly when its cost equals its
cophenetic distance (the largest cost on the tree path between them), which gives the degrees.
At 40 places a step is two to three times faster than Prim's algorithm in Python, and the tree is
the same: where costs within 1e-9 make more than one tree minimal, or the two compiled functions
are missing, the step runs Prim in Python as before, so the ascent takes the previous solver's
steps (bench_patrol: the same bound on 39 of its 40 matrices, the 40th from a shorter tour).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

__all__ = ["one_tree_bound", "one_tree"]

_Tree = Callable[[np.ndarray], tuple[float, np.ndarray]]


def _compiled() -> tuple[Callable[..., np.ndarray], Callable[..., None]] | None:
    """scipy's single-linkage tree and cophenetic distances, checked on three points."""
    try:
        from scipy.cluster import _hierarchy as h  # noqa: PLC0415 (a private module: checked below)
        mst, coph = h.mst_single_linkage, h.cophenetic_distances
        z = mst(np.array([1.0, 3.0, 1.5]), 3)
        out = np.empty(3)
        coph(z, out, 3)
        if not np.allclose(out, [1.0, 1.5, 1.5]):
            return None
        return mst, coph
    except (ImportError, AttributeError, TypeError, ValueError):
        return None


_FAST = _compiled()
TIE = 1e-9  # costs closer than this are equal (the previous solver's Prim broke such ties its way)


def one_tree(d: list[list[float]], pi: list[float]) -> tuple[float, list[int]]:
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


def _trees(d: list[list[float]]) -> _Tree:
    """`one_tree` of this matrix, from the compiled clustering where it applies."""
    n = len(d)
    if _FAST is None or n < 5:
        return lambda pi: _as_array(one_tree(d, pi.tolist()))
    mst, coph = _FAST
    m = n - 1
    a = np.asarray(d, dtype=float)
    iu, ju = np.triu_indices(m, 1)
    ends = np.concatenate([iu, ju])
    base, row0 = a[1:, 1:][iu, ju], a[0, 1:]
    yb, cd, both = np.empty(len(iu)), np.empty(len(iu)), np.empty(2 * len(iu), dtype=bool)
    deg = np.empty(n, dtype=np.int64)

    def tree(pi: np.ndarray) -> tuple[float, np.ndarray]:
        p = pi[1:]
        y = np.add(base, p[ju], out=yb)
        np.add(y, p[iu], out=y)
        z = mst(y, m)
        coph(z, cd, m)
        on = both[:len(iu)]
        # a tree edge's cost is the largest on its own tree path; a pair within rounding of it
        # is a tie (more than one minimal tree): Prim's choice then, as before
        np.less_equal(y, cd + TIE, out=on)
        both[len(iu):] = on
        sel = ends[both]
        if len(sel) != 2 * (m - 1):
            return _as_array(one_tree(d, pi.tolist()))
        deg[0] = 2
        deg[1:] = np.bincount(sel, minlength=m)
        c0 = row0 + p
        j, k = np.argsort(c0, kind="stable")[:2].tolist()
        deg[1 + j] += 1
        deg[1 + k] += 1
        return float(z[:, 2].sum()) + (float(c0[j]) + float(c0[k])) + 2.0 * float(pi[0]), deg

    return tree


def _as_array(r: tuple[float, list[int]]) -> tuple[float, np.ndarray]:
    return r[0], np.asarray(r[1], dtype=np.int64)


def _ascent(tree: _Tree, n: int, upper: float, iterations: int, pi: np.ndarray, lam: float,
            smooth: bool) -> tuple[float, np.ndarray]:
    """Subgradient ascent from penalties `pi`: the best bound and its penalties."""
    best, best_pi, stale = -float("inf"), pi, 0
    last: np.ndarray | None = None
    for _ in range(iterations):
        cost, deg = tree(pi)
        bound = cost - 2.0 * float(pi.sum())
        if bound > best + 1e-9:
            best, best_pi, stale = bound, pi, 0
        else:
            stale += 1
            if stale >= 5:
                lam, stale = lam / 2.0, 0
        g = (deg - 2).astype(float)
        if not g.any() or lam < 1e-6 or upper - bound <= 1e-9:
            break  # the 1-tree is a tour (so the bound is its length), or no step is left
        if smooth and last is not None:
            g = 0.5 * g + 0.5 * last
        last = g
        norm = float(g @ g)
        if norm == 0.0:
            break
        pi = pi + (lam * (upper - bound) / norm) * g
    return best, best_pi


def one_tree_bound(d: Sequence[Sequence[float]], upper: float, iterations: int = 100) -> float:
    """Held-Karp lower bound of the tour length: subgradient ascent on the 1-tree with
    Volgenant-Jonker's smoothed direction (half the last step's), the step halved after five steps
    without a better bound; when that ends within 0.1 % of `upper`, plain steps from its best
    penalties try to close the gap (which proves the tour optimal)."""
    n = len(d)
    if n <= 3:
        return upper
    dl = [list(map(float, r)) for r in d]
    tree = _trees(dl)
    best, pi = _ascent(tree, n, upper, iterations, np.zeros(n), 1.0, True)
    if 1e-9 < upper - best <= 1e-3 * upper:
        best = max(best, _ascent(tree, n, upper, iterations, pi, 0.5, False)[0])
    return min(float(best), upper)
