"""A line chart as SVG text, written by hand (no plotting library): series of (x, y) points on
log or linear axes, with ticks, a grid, reference lines and a legend. Pure: returns the text."""

from __future__ import annotations

import math
from collections.abc import Sequence
from html import escape

__all__ = ["line_chart"]

COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2")
MARKS = ("circle", "square", "triangle", "diamond")


def _ticks(lo: float, hi: float, log: bool) -> list[float]:
    if log:
        return [10.0 ** e for e in range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1)]
    step = 10 ** math.floor(math.log10((hi - lo) or 1.0))
    if (hi - lo) / step < 4:
        step /= 2
    return [round(lo - lo % step + i * step, 10) for i in range(int((hi - lo) / step) + 2)]


def _label(v: float) -> str:
    if v >= 1e4 or (0 < v < 1e-2):
        return f"1e{int(round(math.log10(v)))}" if v > 0 and math.log10(v).is_integer() else f"{v:.0e}"
    return f"{v:g}"


def _mark(kind: str, x: float, y: float, colour: str) -> str:
    if kind == "square":
        return f'<rect x="{x - 3.5:.1f}" y="{y - 3.5:.1f}" width="7" height="7" fill="{colour}"/>'
    if kind == "triangle":
        return f'<polygon points="{x:.1f},{y - 4.5:.1f} {x - 4:.1f},{y + 3:.1f} {x + 4:.1f},{y + 3:.1f}" fill="{colour}"/>'
    if kind == "diamond":
        return f'<polygon points="{x:.1f},{y - 4.5:.1f} {x + 4:.1f},{y:.1f} {x:.1f},{y + 4.5:.1f} {x - 4:.1f},{y:.1f}" ' \
               f'fill="{colour}"/>'
    return f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3.5" fill="{colour}"/>'


def line_chart(series: Sequence[tuple[str, Sequence[tuple[float, float]]]], *, title: str, x_label: str,
               y_label: str, log_x: bool = True, log_y: bool = True,
               hlines: Sequence[tuple[str, float]] = (), width: int = 900, height: int = 440) -> str:
    """`series`: (name, points) each; `hlines`: (name, y) reference lines. Points <= 0 on a log axis
    are left out (they have no place there)."""
    pts = [(n, sorted((x, y) for x, y in p if (x > 0 or not log_x) and (y > 0 or not log_y))) for n, p in series]
    pts = [(n, p) for n, p in pts if p]
    xs = [x for _, p in pts for x, _ in p] or [1.0, 10.0]
    ys = [y for _, p in pts for _, y in p] + [y for _, y in hlines] or [1.0, 10.0]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    if x0 == x1:
        x0, x1 = (x0 / 2, x1 * 2) if log_x else (x0 - 1, x1 + 1)
    if y0 == y1:
        y0, y1 = (y0 / 2, y1 * 2) if log_y else (y0 - 1, y1 + 1)
    xt, yt = _ticks(x0, x1, log_x), _ticks(y0, y1, log_y)
    x0, x1, y0, y1 = min(xt[0], x0), max(xt[-1], x1), min(yt[0], y0), max(yt[-1], y1)
    left, right, top, bottom = 70, 250, 40, 60  # the legend goes right of the plot
    pw, ph = width - left - right, height - top - bottom

    def fx(x: float) -> float:
        f = (math.log10(x) - math.log10(x0)) / (math.log10(x1) - math.log10(x0)) if log_x else (x - x0) / (x1 - x0)
        return left + f * pw

    def fy(y: float) -> float:
        f = (math.log10(y) - math.log10(y0)) / (math.log10(y1) - math.log10(y0)) if log_y else (y - y0) / (y1 - y0)
        return top + ph - f * ph

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="11">',
           f'<rect width="{width}" height="{height}" fill="white"/>',
           f'<text x="{width / 2}" y="22" text-anchor="middle" font-size="14">{escape(title)}</text>']
    for t in xt:
        if x0 <= t <= x1:
            out.append(f'<line x1="{fx(t):.1f}" y1="{top}" x2="{fx(t):.1f}" y2="{top + ph}" stroke="#ddd"/>')
            out.append(f'<text x="{fx(t):.1f}" y="{top + ph + 16}" text-anchor="middle">{_label(t)}</text>')
    for t in yt:
        if y0 <= t <= y1:
            out.append(f'<line x1="{left}" y1="{fy(t):.1f}" x2="{left + pw}" y2="{fy(t):.1f}" stroke="#ddd"/>')
            out.append(f'<text x="{left - 6}" y="{fy(t) + 4:.1f}" text-anchor="end">{_label(t)}</text>')
    out.append(f'<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="#444"/>')
    out.append(f'<text x="{left + pw / 2}" y="{height - 18}" text-anchor="middle">{escape(x_label)}</text>')
    out.append(f'<text x="16" y="{top + ph / 2}" text-anchor="middle" '
               f'transform="rotate(-90 16 {top + ph / 2})">{escape(y_label)}</text>')
    legend: list[tuple[str, str, str, bool]] = []
    for i, (name, p) in enumerate(pts):
        c, m = COLOURS[i % len(COLOURS)], MARKS[i % len(MARKS)]
        out.append('<polyline fill="none" stroke="{}" stroke-width="1.6" points="{}"/>'.format(
            c, " ".join(f"{fx(x):.1f},{fy(y):.1f}" for x, y in p)))
        out += [_mark(m, fx(x), fy(y), c) for x, y in p]
        legend.append((name, c, m, False))
    for name, y in hlines:
        if y0 <= y <= y1:
            out.append(f'<line x1="{left}" y1="{fy(y):.1f}" x2="{left + pw}" y2="{fy(y):.1f}" stroke="grey" '
                       'stroke-dasharray="3,3"/>')
            legend.append((name, "grey", "", True))
    lx = left + pw + 12
    for i, (name, c, m, dashed) in enumerate(legend):
        y = top + 14 + 16 * i
        dash = ' stroke-dasharray="3,3"' if dashed else ""
        out.append(f'<line x1="{lx}" y1="{y - 4}" x2="{lx + 20}" y2="{y - 4}" stroke="{c}"{dash}/>')
        if m:
            out.append(_mark(m, lx + 10, y - 4, c))
        out.append(f'<text x="{lx + 26}" y="{y}">{escape(name)}</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"
