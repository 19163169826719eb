"""Drive kinematics of the paper's robot classes, as closed-form motion segments.

- differential (kirobot1, nrlab02_1): rotates in place, then drives straight;
- tricycle (nrlab04_1): cannot rotate in place; it turns along an arc of at least its minimum
  turning radius, then drives straight (a forward Dubins "CS" path to the point);
- omnidirectional (smartcookie1): strafes straight to the point, heading unchanged.

Segments are exact (no numeric integration), so a 100 m road costs one segment, and `pose_at`
interpolates any instant for progress reports and sensing.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

from schemas.sensors import Pose  # the one pose type: x, y (m) and yaw (rad) here; z, pitch, roll stay 0

__all__ = ["DriveKind", "Kinematics", "Segment", "plan_motion", "plan_spin", "pose_at", "duration_of",
           "length_of"]

TAU = 2 * math.pi


class DriveKind(enum.StrEnum):
    DIFFERENTIAL = "differential"
    TRICYCLE = "tricycle"
    OMNIDIRECTIONAL = "omnidirectional"


_BY_CLASS = {"DifferentialRobot": DriveKind.DIFFERENTIAL, "TricycleRobot": DriveKind.TRICYCLE,
             "OmnidirectionalRobot": DriveKind.OMNIDIRECTIONAL}


@dataclass(frozen=True, kw_only=True)
class Kinematics:
    kind: DriveKind
    velocity: float  # m/s, the map's `velocity`
    footprint: float = 0.6  # m, the map's `footPrintSize`
    turn_rate: float = 0.8  # rad/s in place (differential, omnidirectional)

    @property
    def min_radius(self) -> float:
        """Tricycles turn on a circle no tighter than their footprint."""
        return max(0.5, self.footprint)

    @classmethod
    def from_classes(cls, classes: Sequence[str], velocity: float, footprint: float | None) -> Kinematics:
        kind = next((_BY_CLASS[c] for c in classes if c in _BY_CLASS), DriveKind.DIFFERENTIAL)
        return cls(kind=kind, velocity=velocity, footprint=footprint if footprint else 0.6)


@dataclass(frozen=True)
class Segment:
    """rotate: yaw changes in place; arc: around `center` by `sweep` (signed); line: straight; wait."""

    kind: str
    start: Pose
    end: Pose
    duration: float
    length: float = 0.0  # metres travelled
    center: tuple[float, float] = (0.0, 0.0)
    sweep: float = 0.0


def _wrap(a: float) -> float:
    return (a + math.pi) % TAU - math.pi


def _line(p: Pose, x: float, y: float, v: float, yaw: float | None = None) -> Segment:
    d = math.hypot(x - p.x, y - p.y)
    end = Pose(x=x, y=y, yaw=p.yaw if yaw is None else yaw)
    return Segment("line", p, end, d / v, d)


def _rotate(p: Pose, yaw: float, rate: float) -> Segment:
    d = _wrap(yaw - p.yaw)
    return Segment("rotate", p, Pose(x=p.x, y=p.y, yaw=p.yaw + d), abs(d) / rate, 0.0, (p.x, p.y), d)


def _arc_then_line(p: Pose, x: float, y: float, r: float, v: float, depth: int = 0) -> list[Segment]:
    c, s = math.cos(p.yaw), math.sin(p.yaw)
    lx, ly = c * (x - p.x) + s * (y - p.y), -s * (x - p.x) + c * (y - p.y)
    if abs(ly) < 1e-9 and lx >= 0:
        return [_line(p, x, y, v)]
    sign = 1.0 if ly >= 0 else -1.0
    dist = math.hypot(lx, sign * ly - r)
    if dist < r + 1e-9:  # the point is inside the turning circle: swing a half circle away first
        if depth >= 2:
            return [_line(p, x, y, v)]  # degenerate geometry: accept a short skid
        half = _arc(p, -sign, math.pi, r, v)
        return [half, *_arc_then_line(half.end, x, y, r, v, depth + 1)]
    beta = math.atan2(sign * ly - r, lx)
    phi = (beta - math.acos(r / dist) + math.pi / 2) % TAU
    out: list[Segment] = []
    q = p
    if phi > 1e-9:
        seg = _arc(p, sign, phi, r, v)
        out.append(seg)
        q = seg.end
    out.append(_line(q, x, y, v))
    return out


def _arc(p: Pose, sign: float, phi: float, r: float, v: float) -> Segment:
    cx, cy = p.x - sign * r * math.sin(p.yaw), p.y + sign * r * math.cos(p.yaw)
    a0 = p.yaw - sign * math.pi / 2
    a1 = a0 + sign * phi
    end = Pose(x=cx + r * math.cos(a1), y=cy + r * math.sin(a1), yaw=p.yaw + sign * phi)
    return Segment("arc", p, end, r * phi / v, r * phi, (cx, cy), sign * phi)


def plan_motion(kin: Kinematics, pose: Pose, x: float, y: float, speed: float | None = None) -> tuple[Segment, ...]:
    """Segments that take the robot from `pose` to (x, y) at `speed` (capped by its velocity)."""
    v = min(kin.velocity, speed) if speed else kin.velocity
    if math.hypot(x - pose.x, y - pose.y) < 1e-6:
        return ()
    heading = math.atan2(y - pose.y, x - pose.x)
    if kin.kind is DriveKind.OMNIDIRECTIONAL:
        return (_line(pose, x, y, v),)
    if kin.kind is DriveKind.DIFFERENTIAL:
        rot = _rotate(pose, heading, kin.turn_rate)
        return (rot, _line(rot.end, x, y, v)) if rot.duration > 1e-9 else (_line(pose, x, y, v),)
    return tuple(_arc_then_line(pose, x, y, kin.min_radius, v))


def plan_spin(kin: Kinematics, pose: Pose) -> tuple[Segment, ...]:
    """A full turn to look around: in place, or (tricycle) once around its smallest circle."""
    if kin.kind is DriveKind.TRICYCLE:
        return (_arc(pose, 1.0, TAU - 1e-9, kin.min_radius, kin.velocity),)
    return (Segment("rotate", pose, Pose(x=pose.x, y=pose.y, yaw=pose.yaw), TAU / kin.turn_rate, 0.0, (pose.x, pose.y),
                    TAU),)


def duration_of(segments: Sequence[Segment]) -> float:
    return sum(s.duration for s in segments)


def length_of(segments: Sequence[Segment]) -> float:
    return sum(s.length for s in segments)


def pose_at(segments: Sequence[Segment], t: float) -> Pose:
    """The pose `t` seconds into the motion (clamped to its ends)."""
    if not segments:
        raise ValueError("pose_at needs at least one segment")
    for seg in segments:
        if t <= seg.duration or seg is segments[-1]:
            f = 1.0 if seg.duration <= 0 else max(0.0, min(1.0, t / seg.duration))
            a, b = seg.start, seg.end
            if seg.kind == "arc":
                r = math.hypot(a.x - seg.center[0], a.y - seg.center[1])
                ang = math.atan2(a.y - seg.center[1], a.x - seg.center[0]) + seg.sweep * f
                return Pose(x=seg.center[0] + r * math.cos(ang), y=seg.center[1] + r * math.sin(ang), yaw=a.yaw + seg.sweep * f)
            if seg.kind == "rotate":
                return Pose(x=a.x, y=a.y, yaw=a.yaw + seg.sweep * f)
            return Pose(x=a.x + (b.x - a.x) * f, y=a.y + (b.y - a.y) * f, yaw=a.yaw + _wrap(b.yaw - a.yaw) * f)
        t -= seg.duration
    return segments[-1].end
