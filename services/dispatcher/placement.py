"""Where a task would go on each robot, and what it would cost there: the dispatcher's options.

A task's place in a robot's queue is after every task of the same or a higher priority; its cost
is the planner's duration from where the robot will be when the tasks ahead are done. Live robots
are planned in the order of a lower bound on their finish (`bounds.py`), and one whose bound is past
the best finish found is not planned. Pure: the planner and the geometry are injected.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from schemas.fleet import Candidate, Obstacle, SubmitRequest
from schemas.messages import TaskKind

from .bounds import Distances, Geometry, islands, lower_bound, ride_waits, shortest, stops
from .costs import CheckedPlanner, Costs, Leg, NoLeg, Planner, Prefetch
from .obstacles import PlaceKinds
from .table import Entry, TaskTable

__all__ = ["RobotView", "Placement", "secs", "SPREAD", "SLACK"]

#: A round that has no feasible plan yet asks, with the robot of the lowest bound it lacks a plan of,
#: only those whose bound is within SPREAD x that bound + SLACK s: the bounds are most often the
#: plans' durations (every ride counted), so the first plan usually rules the others out. Those
#: further off wait for the next round, which asks every robot whose bound is below the best plan.
SPREAD = 1.1
SLACK = 5.0


@dataclass
class RobotView:
    robot: str
    place: str = ""  # "" until known: the planner then uses the map's isLocatedAt
    home: str = ""
    live: bool = False
    current: str | None = None  # the task it is starting or executing
    queue: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Option:
    cand: Candidate
    queue: tuple[str, ...] = ()  # the robot's queue with the task in it
    times: tuple[tuple[str, float, float, str, str, float], ...] = ()  # (tid, start, finish, from, end, dur)
    delay: float = 0.0
    ahead: int = 0  # tasks before it on the robot (the current one included)


def secs(x: float | None) -> str:
    return "?" if x is None else f"{x:.0f} s"


class Placement:
    """The option-finding half of `DispatcherCore` (which sets these attributes)."""

    planner: Planner
    checked: CheckedPlanner
    clock: Callable[[], float]
    places: PlaceKinds
    table: TaskTable
    robots: dict[str, RobotView]
    geometry: Callable[[str], Geometry | None]
    locate: Callable[[str], str | None]
    waits: Callable[[], Mapping[str, float]]  # the shared places' expected waits now (plans are asked with them)
    _geo: dict[str, Geometry | None]
    _graphs: dict[str, Mapping[str, tuple[tuple[str, float], ...]]]
    _dist: dict[tuple[str, str], tuple[Mapping[str, tuple[tuple[str, float], ...]], Distances]]
    _islands: dict[str, tuple[Mapping[str, tuple[tuple[str, float], ...]], dict[str, int]]]

    def _robots_for(self, req: SubmitRequest) -> list[RobotView]:
        if req.robot:
            return [self.robots.get(req.robot, RobotView(robot=req.robot))]
        return [self.robots[r] for r in sorted(self.robots)]

    def _option(self, entry: Entry, v: RobotView, costs: Costs, now: float) -> Option:
        r = v.robot
        if r in entry.excluded:
            return Option(Candidate(robot=r, feasible=False, obstacle=Obstacle.ROBOT, subject=r,
                                     reason=f"{r} already failed or refused this task"))
        if r not in self.robots:
            return Option(Candidate(robot=r, feasible=False, obstacle=Obstacle.ROBOT, subject=r,
                                     reason=f"no robot {r} in the fleet (robots: {', '.join(sorted(self.robots))})"))
        pos = self._pos(entry, v)
        seq = (*v.queue[:pos], entry.task_id, *v.queue[pos:])
        times = self._timeline(v, seq, costs, now, new=entry.task_id)
        if isinstance(times, NoLeg):
            c = times.candidate(r, v.place)
            return Option(c)
        mine = next(t for t in times if t[0] == entry.task_id)
        delay = sum(t[2] - (self.table.get(t[0]).estimate_finish or t[2]) for t in times[seq.index(entry.task_id) + 1:])
        cand = Candidate(robot=r, feasible=v.live, start=mine[1], finish=mine[2], duration=mine[5],
                         from_place=mine[3])
        if not v.live:
            cand = Candidate(robot=r, feasible=False, duration=mine[5], from_place=mine[3], obstacle=Obstacle.ROBOT,
                             subject=r, reason=f"{r} is not on the bus (it could do it in {secs(mine[5])})")
        return Option(cand, queue=seq, times=times, delay=delay, ahead=pos + (v.current is not None))

    def _options(self, entry: Entry, costs: Costs, now: float) -> list[Option]:
        """Every robot's option. Live robots are planned in the order of a lower bound on their finish;
        one whose bound is past the best finish so far is not planned (it cannot win). Robots off
        the bus are planned only when no live robot can do the task (to tell queued from refused).
        A collecting round with no feasible plan yet stops at a bound past SPREAD of the first it
        lacks a plan of (the choice is the same: a later round plans whoever can still win)."""
        views = self._robots_for(entry.request)
        live = [v for v in views if v.live and v.robot in self.robots and v.robot not in entry.excluded]
        task, learnt = entry.request, entry.request.task is not TaskKind.DELIVERY or bool(entry.request.pickup)
        if not learnt and len(live) > 1 and task.stuff:
            # where the stuff is (the same for every robot: the map's place of it) bounds start -> stuff -> goal
            pre = costs.prefetch
            if pre is None:
                where = self.locate(task.stuff)
            else:  # asked once per submission, not in each of its rounds
                where = pre.located[task.stuff] if task.stuff in pre.located else self.locate(task.stuff)
                pre.located[task.stuff] = where
            if where:
                task, learnt = dataclasses.replace(task, pickup=where), True
        ranked = []
        path = self._bounds(costs.prefetch)
        waits = self.waits()  # this round's: the bounds' waits are the plans' (a kept bound would be of another moment)

        def bound(v: RobotView, task: SubmitRequest, place: str) -> float:
            lb = path(v, task, place)
            return lb + self._ride_waits(v, task, place, waits) if waits and not math.isinf(lb) else lb

        for v in live:
            ahead = self._timeline(v, v.queue[:self._pos(entry, v)], costs, now)
            t, place = self._origin(v, now) if isinstance(ahead, NoLeg) or not ahead else (ahead[-1][2], ahead[-1][4])
            ranked.append((t + bound(v, task, place), v.robot, v, t, place))
        ranked.sort(key=lambda x: (x[0], x[1]))
        out: dict[str, Option] = {}
        best: tuple[float, str] | None = None
        first: float | None = None  # the bound of the first robot whose plan this round lacks
        while ranked:
            lb, r, v, t, place = ranked.pop(0)
            if best is None and first is not None and lb > first * SPREAD + SLACK:
                return []  # a collecting round asks the most promising robots first: their plans may rule it out
            if best is not None and lb > best[0] + 1e-9:
                if math.isinf(lb):  # it cannot at all: say why from what the map says of it
                    ob, subject, why = self._off_graph(v, task, place)
                else:
                    ob, subject, why = None, "", (f"{r} cannot finish before {secs(lb)} (shortest distances at its "
                                                  "velocity, and the car waits of its rides)")
                out[r] = Option(Candidate(robot=r, feasible=False, planned=False, start=t, from_place=place,
                                          obstacle=ob, subject=subject,
                                          reason=f"not planned: {why}, and {best[1]} finishes at {secs(best[0])}"))
                continue
            lacked = costs.pending
            o = out[r] = self._option(entry, v, costs, now)
            if costs.full:
                return []  # a collecting round with all the plans it may ask for: the rest waits for them
            if first is None and costs.pending and not lacked:
                first = lb
            if o.cand.feasible and o.cand.finish is not None and (best is None or o.cand.finish < best[0]):
                best = (o.cand.finish, r)
            if not learnt and o.cand.feasible:
                # where the stuff is (the same for every robot: the map's place of it): the others'
                # bounds now go start -> stuff -> goal
                leg = costs.leg(r, o.cand.from_place or "", entry.task_id)
                if isinstance(leg, Leg) and leg.pickup:
                    learnt = True
                    task = dataclasses.replace(entry.request, pickup=leg.pickup)
                    ranked = sorted(((t2 + bound(v2, task, p2), r2, v2, t2, p2) for _lb, r2, v2, t2, p2 in ranked),
                                    key=lambda x: (x[0], x[1]))
        for v in views:
            if v.robot in out:
                continue
            if best is not None and not v.live and v.robot in self.robots and v.robot not in entry.excluded:
                out[v.robot] = Option(Candidate(robot=v.robot, feasible=False, obstacle=Obstacle.ROBOT, subject=v.robot,
                                                 reason=f"{v.robot} is not on the bus"))
            elif costs.pending:  # planned only when no live robot can: known once the live ones' plans are in
                out[v.robot] = Option(Candidate(robot=v.robot, feasible=False, planned=False,
                                                 reason="waiting for the live robots' plans"))
            else:
                out[v.robot] = self._option(entry, v, costs, now)
        return [out[v.robot] for v in views]

    def _off_graph(self, v: RobotView, task: SubmitRequest, place: str) -> tuple[Obstacle, str, str]:
        """Why a robot with an infinite bound cannot do a task: the first place of it the robot may
        never use (outside its area, a stair, too narrow, an elevator it cannot open, or not in the
        map), else no way between them."""
        geo, r = self._geometry(v.robot), v.robot
        if geo is None:
            return Obstacle.ROUTE, "", "no way"
        todo = stops(task, place, v.home)
        for p in todo:
            why = geo.barred.get(p)
            if why is not None or p not in geo.graph:
                return self._barred(r, p, why)
        for a, b in zip(todo, todo[1:], strict=False):  # a barred place between two parts of its graph
            near, far = self._distances(geo, a), self._distances(geo, b)
            if b in near:
                continue
            for x in sorted(geo.barred_links):
                ns = geo.barred_links[x]
                if any(n in near for n in ns) and any(n in far for n in ns):
                    return self._barred(r, x, geo.barred[x])
        return Obstacle.ROUTE, "", f"no way from {place or 'its place'} along the places {r} may use (its area, " \
                                   "stairs, widths)"

    def _barred(self, r: str, p: str, why: Obstacle | None) -> tuple[Obstacle, str, str]:
        if why is Obstacle.STAIRS:
            return why, p, f"{p} is a stair and {r} cannot climb stairs"
        if why is Obstacle.WIDTH:
            return why, p, f"{p} is narrower than {r}'s footprint"
        if why is Obstacle.ELEVATOR:
            return why, p, f"{p} cannot be opened by {r}"
        if why is Obstacle.AREA or p in self.places:
            return Obstacle.AREA, p, f"{p} is outside {r}'s working area"
        return Obstacle.UNKNOWN_PLACE, p, f"{p} is not a place of the map"

    def _bounds(self, pre: Prefetch | None) -> Callable[[RobotView, SubmitRequest, str], float]:
        """`_bound`, kept across the rounds of a submission (each round ranks every live robot)."""
        if pre is None:
            return self._bound
        if pre.bounds_of is not self._geo:  # the map changed: the geometries are new
            pre.bounds, pre.bounds_of = {}, self._geo
        memo = pre.bounds

        def bound(v: RobotView, task: SubmitRequest, place: str) -> float:
            key = (v.robot, place, v.home, task.pickup or "")
            if key not in memo:
                memo[key] = self._bound(v, task, place)
            return memo[key]

        return bound

    def _bound(self, v: RobotView, task: SubmitRequest, place: str) -> float:
        geo = self._geometry(v.robot)
        return lower_bound(geo, task, place, home=v.home,
                           dist=None if geo is None else (lambda src: self._distances(geo, src)))

    def _ride_waits(self, v: RobotView, task: SubmitRequest, place: str, waits: Mapping[str, float]) -> float:
        """The waits for cars every plan of the task pays at least (`bounds.ride_waits`)."""
        geo = self._geometry(v.robot)
        if geo is None or not geo.cars:
            return 0.0
        hit = self._islands.get(geo.graph_key)
        if hit is None or hit[0] is not geo.graph:
            hit = self._islands[geo.graph_key] = (geo.graph, islands(geo))
        return ride_waits(geo, task, place, hit[1], waits, home=v.home)

    def _geometry(self, robot: str) -> Geometry | None:
        """A robot's geometry, asked once; robots with equal graphs get the same graph object, so that
        the distances from a place are computed once for all of them (equal digests, equal graphs)."""
        known = self._geo  # replaced, not cleared, when the map changes (another thread may do it)
        if robot not in known:
            geo = self.geometry(robot)
            if geo is not None and geo.graph_key:
                shared = self._graphs.setdefault(geo.graph_key, geo.graph)
                if shared is not geo.graph:
                    geo = dataclasses.replace(geo, graph=shared)
            known[robot] = geo
        return known[robot]

    def _distances(self, geo: Geometry, source: str) -> Distances:
        key = (geo.graph_key, source)
        hit = self._dist.get(key)
        if hit is not None and hit[0] is geo.graph:
            return hit[1]
        d = shortest(geo, source)
        if len(self._dist) >= 512:
            self._dist.pop(next(iter(self._dist)))
        self._dist[key] = (geo.graph, d)
        return d

    def _pos(self, entry: Entry, v: RobotView) -> int:
        """Where a task goes in a robot's queue: after every task of the same or a higher priority."""
        pos = 0
        for i, tid in enumerate(v.queue):
            if self.table.get(tid).request.priority >= entry.request.priority:
                pos = i + 1
        return pos

    def _origin(self, v: RobotView, now: float) -> tuple[float, str]:
        """When and where a robot is free of its current task."""
        if v.current is None:
            return now, v.place
        cur = self.table.get(v.current)
        return max(now, cur.estimate_finish if cur.estimate_finish is not None else now), cur.end_place or v.place

    def _timeline(self, v: RobotView, seq: tuple[str, ...] | list[str], costs: Costs, now: float,
                  new: str = "") -> tuple[tuple[str, float, float, str, str, float], ...] | NoLeg:
        """When and from where each task of a robot's queue would run (or why one cannot)."""
        t, place = self._origin(v, now)
        out = []
        for tid in seq:
            e = self.table.get(tid) if tid != new else None
            if e is not None and e.from_place == place and e.estimate_start is not None \
                    and e.estimate_finish is not None:  # unchanged start: reuse the estimate
                d, end = e.estimate_finish - e.estimate_start, e.end_place
            else:
                if tid not in costs.tasks:
                    costs.tasks[tid] = self.table.get(tid).request
                leg = costs.leg(v.robot, place, tid)
                if isinstance(leg, NoLeg):
                    if tid != new:
                        return NoLeg(Obstacle.ROUTE, tid, f"{tid}, behind it in {v.robot}'s queue, would have no plan "
                                                         f"from {place or 'its place'}: {leg.reason}")
                    return leg
                d, end = leg.duration, leg.end
            out.append((tid, t, t + d, place, end, d))
            t, place = t + d, end
        return tuple(out)

    def _apply_times(self, times: tuple[tuple[str, float, float, str, str, float], ...]) -> None:
        for tid, s, f, frm, end, _d in times:
            e = self.table.get(tid)
            e.estimate_start, e.estimate_finish, e.from_place, e.end_place = s, f, frm, end

    def _costs(self, tasks: Mapping[Any, SubmitRequest], prefetch: Prefetch | None = None) -> Costs:
        return Costs(self.planner, dict(tasks), places=self.places,
                     homes={r: v.home for r, v in self.robots.items() if v.home}, prefetch=prefetch,
                     checked=self.checked)

    @staticmethod
    def _explain(best: Option, cands: tuple[Candidate, ...]) -> str:
        c, ahead = best.cand, best.ahead
        text = (f"{c.robot} finishes soonest, at {secs(c.finish)} ({secs(c.duration)} of plan from "
                f"{c.from_place or 'where it is'}" + (f", after {ahead} task(s) ahead" if ahead else "") + ")")
        others = [f"{o.robot} at {secs(o.finish)}" for o in cands if o.feasible and o.robot != c.robot]
        if others:
            text += "; then " + ", ".join(others)
        slower = [o.robot for o in cands if not o.planned and o.obstacle is None]
        if slower:
            text += "; cannot finish sooner (by shortest distances, not planned): " + ", ".join(slower)
        if any(not o.feasible and (o.planned or o.obstacle is not None) for o in cands):
            text += "; cannot: " + Placement._obstacles(cands)
        return text

    @staticmethod
    def _obstacles(cands: tuple[Candidate, ...]) -> str:
        parts = []
        for o in cands:
            if o.feasible or (not o.planned and o.obstacle is None):
                continue
            kind = o.obstacle.value if o.obstacle else "other"
            parts.append(f"{o.robot}: {kind}{' ' + o.subject if o.subject else ''} ({o.reason})")
        return "; ".join(parts) or "no robots in the fleet"
