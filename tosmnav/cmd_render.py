"""`tosmnav render`: pictures of a site's explicit model and of the paper's scenarios' plans.

    tosmnav render --out docs/img                        # paper-map.png: outdoors and every floor
    tosmnav render --out out --plan delivery --plan guidance
    tosmnav render --site skku --robot kirobot2 --out out # one robot's on-demand database only

Everything runs on in-process cores (no bus). A scenario with a place that gets blocked during
execution (the delivery, Figure 8) is drawn with its first plan and its re-plan in two colours.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from schemas import ChangeKind, MapChange, MapUpdate, PlanReply

__all__ = ["register", "run_render"]


def register(sub: Any, zenoh_args: Any) -> None:
    del zenoh_args  # no bus
    p = sub.add_parser("render", help="draw the explicit model and plans over it (PNG)")
    p.add_argument("--site", default="paper", help="paper | skku | x10 | gen:... | FILE.ttl")
    p.add_argument("--robot", default=None, help="draw only this robot's on-demand database")
    p.add_argument("--plan", action="append", default=[], metavar="SCENARIO",
                   help="overlay a scenario's plan (repeatable; 'all' for every scenario)")
    p.add_argument("--out", type=Path, required=True, help="directory for the PNG files")
    p.add_argument("--scale", type=float, default=12.0, help="pixels per metre (default 12)")
    p.add_argument("--separate", action="store_true", help="one file per view instead of one tiled sheet")
    p.add_argument("--no-map", action="store_true", help="only the plan pictures")
    p.add_argument("--no-labels", action="store_true")
    p.set_defaults(func=run_render)


def _cores(site: str, cache: dict[str, Any]) -> Any:
    if site not in cache:
        from services.knowledge.core import KnowledgeCore
        from services.knowledge.sites import resolve_site
        from services.planner.core import PlannerCore

        kc = KnowledgeCore(resolve_site(site).turtle, site_name=site)
        cache[site] = (kc, PlannerCore(ondemand=kc.ondemand))
    return cache[site]


def _model(kc: Any, robot: str | None) -> Any:
    from services.viz.render import merge_databases

    return merge_databases([kc.ondemand(robot)] if robot else (kc.ondemand(r) for r in kc.robots()))


def _sheet(model: Any, views: Any, tracks: Any, *, scale: float, labels: bool, blocked: tuple[str, ...] = ()
           ) -> list[tuple[str, Any]]:
    from services.viz.render import draw_plans, render_view

    out = []
    for view in views:
        r = render_view(model, view, scale=scale, labels=labels)
        touched = draw_plans(r, model, tracks, blocked=blocked) if tracks else set()
        if not tracks or touched:
            out.append((view.name, r.image))
    return out


def _write(out: Path, stem: str, images: list[tuple[str, Any]], separate: bool) -> list[Path]:
    from services.viz.render import save_png, tile

    if separate:
        return [save_png(out / f"{stem}-{name}.png", img) for name, img in images]
    return [save_png(out / f"{stem}.png", tile([img for _, img in images]))] if images else []


def _replan(kc: Any, pc: Any, sc: Any) -> tuple[PlanReply | None, tuple[str, ...]]:
    """Block the scenario's place the way perception would, re-plan, clear it again."""
    if not (sc.blocked_after and sc.replan_from):
        return None, ()
    kc.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_BLOCKED, subject=sc.blocked_after),),
                       source="render"))
    try:
        again = pc.plan(dataclasses.replace(sc.request, start=sc.replan_from, pickup=None))
    finally:
        kc.apply(MapUpdate(changes=(MapChange(kind=ChangeKind.PLACE_CLEARED, subject=sc.blocked_after),),
                           source="render"))
    return again, (sc.blocked_after,)


def run_render(args: argparse.Namespace) -> int:
    from services.viz.render import plan_track, site_views

    from .scenarios import SCENARIOS

    cache: dict[str, Any] = {}
    written: list[Path] = []
    labels = not args.no_labels
    if not args.no_map:
        kc, _ = _cores(args.site, cache)
        model = _model(kc, args.robot)
        stem = f"{args.site}-{args.robot}-map" if args.robot else f"{args.site}-map"
        written += _write(args.out, stem, _sheet(model, site_views(model), (), scale=args.scale, labels=labels),
                          args.separate)
    names = [s.name for s in SCENARIOS] if "all" in args.plan else args.plan
    known = {s.name: s for s in SCENARIOS}
    unknown = [n for n in names if n not in known]
    if unknown:
        print(f"tosmnav render: unknown scenario {', '.join(unknown)}; known: {', '.join(known)}")
        return 2
    failed = 0
    for name in names:
        sc = known[name]
        kc, pc = _cores(sc.site, cache)
        first = pc.plan(sc.request)
        again, blocked = _replan(kc, pc, sc)
        replies = [r for r in (first, again) if r is not None]
        failed += sum(not r.status.value.startswith("solved") for r in replies)
        labels_ = ["first plan", f"re-plan ({blocked[0]} blocked)" if blocked else ""]
        tracks = [plan_track(r.behaviors, lab) for r, lab in zip(replies, labels_, strict=False)]
        model = _model(kc, args.robot or sc.request.robot)
        written += _write(args.out, name, _sheet(model, site_views(model), tracks, scale=args.scale,
                                                 labels=labels, blocked=blocked), args.separate)
        for r, lab in zip(replies, labels_, strict=False):
            print(f"{name}: {lab or 'plan'}: {r.status.value}, {len(r.behaviors)} behaviors, {r.duration:.0f} s"
                  + (f" — {r.reason}" if r.reason else ""))
    for path in written:
        print(f"wrote {path} ({path.stat().st_size // 1024} KB)")
    return 1 if failed else 0
