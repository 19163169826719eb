"""Tracks: one Kalman filter (filterpy) per object, fed world-frame positions; detections are
associated by class and a gate scaled to the object's size and the filter's uncertainty. Pure.

Objects stand still, so the state is the 3-D position (constant-position model with a small
process noise that lets a moved object be followed). Tracks of one class closer than their size
are merged (two views of one object that did not associate).
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.optimize import linear_sum_assignment

from services.domain.objects import size_radius

__all__ = ["Measurement", "Track", "Tracker", "TrackerConfig"]


@dataclasses.dataclass(frozen=True)
class Measurement:
    object_class: str
    point: tuple[float, float, float]  # world (m)
    sigma: float  # 1-sigma (m)


@dataclasses.dataclass(frozen=True)
class TrackerConfig:
    q: float = 0.005  # process noise (m^2 per frame)
    extent_frac: float = 0.3  # measurement noise grows with the object's size
    gate_factor: float = 0.75  # gate radius: max(gate_min, factor * size)
    gate_min: float = 0.5
    merge_min: float = 0.35
    naive: bool = False  # the paper's pipeline: fixed gate, no size terms, no merging


class Track:
    def __init__(self, tid: int, m: Measurement, cfg: TrackerConfig) -> None:
        self.id = tid
        self.object_class = m.object_class
        self.kf = KalmanFilter(dim_x=3, dim_z=3)
        self.kf.x = np.array(m.point, dtype=float)
        self.kf.F = np.eye(3)
        self.kf.H = np.eye(3)
        self.kf.Q = np.eye(3) * cfg.q
        self.kf.P = self._r(m, cfg)
        self.hits = 1
        self.cfg = cfg

    @staticmethod
    def _r(m: Measurement, cfg: TrackerConfig) -> np.ndarray:
        extra = 0.0 if cfg.naive else (cfg.extent_frac * size_radius(m.object_class)) ** 2
        return np.eye(3) * (m.sigma ** 2 + extra)

    @property
    def position(self) -> tuple[float, float, float]:
        x = self.kf.x
        return (float(x[0]), float(x[1]), float(x[2]))

    @property
    def sigma(self) -> float:
        return float(np.sqrt(np.trace(self.kf.P[:2, :2]) / 2))

    def update(self, m: Measurement) -> None:
        self.kf.update(np.array(m.point, dtype=float), R=self._r(m, self.cfg))
        self.hits += 1


class Tracker:
    def __init__(self, cfg: TrackerConfig | None = None) -> None:
        self.cfg = cfg or TrackerConfig()
        self.tracks: list[Track] = []
        self._ids = itertools.count(1)

    def _gate(self, cls: str) -> float:
        if self.cfg.naive:
            return self.cfg.gate_min
        return max(self.cfg.gate_min, self.cfg.gate_factor * 2 * size_radius(cls))

    def step(self, measurements: list[Measurement]) -> list[Track]:
        """Predict, associate, update or start tracks; returns the tracks updated by this frame."""
        for t in self.tracks:
            t.kf.predict()
        updated: list[Track] = []
        if measurements and self.tracks:
            cost = np.full((len(measurements), len(self.tracks)), 1e6)
            for i, m in enumerate(measurements):
                for j, t in enumerate(self.tracks):
                    if t.object_class != m.object_class:
                        continue
                    d = float(np.hypot(m.point[0] - t.kf.x[0], m.point[1] - t.kf.x[1]))
                    if d <= self._gate(m.object_class):
                        cost[i, j] = d
            rows, cols = linear_sum_assignment(cost)
            taken = set()
            for i, j in zip(rows, cols, strict=True):
                if cost[i, j] < 1e6:
                    self.tracks[j].update(measurements[i])
                    updated.append(self.tracks[j])
                    taken.add(i)
            fresh = [m for i, m in enumerate(measurements) if i not in taken]
        else:
            fresh = list(measurements)
        for m in fresh:
            t = Track(next(self._ids), m, self.cfg)
            self.tracks.append(t)
            updated.append(t)
        if not self.cfg.naive:
            self._merge()
        return [t for t in updated if t in self.tracks]

    def _merge(self) -> None:
        tracks = sorted(self.tracks, key=lambda t: -t.hits)
        kept: list[Track] = []
        for t in tracks:
            host = next((k for k in kept if k.object_class == t.object_class and np.hypot(
                k.kf.x[0] - t.kf.x[0], k.kf.x[1] - t.kf.x[1]) < max(self.cfg.merge_min, size_radius(t.object_class))),
                None)
            if host is None:
                kept.append(t)
                continue
            # information-weighted fusion; the merged track restarts its covariance from both
            pa, pb = np.linalg.inv(host.kf.P), np.linalg.inv(t.kf.P)
            p = np.linalg.inv(pa + pb)
            host.kf.x = p @ (pa @ host.kf.x + pb @ t.kf.x)
            host.kf.P = p
            host.hits += t.hits
        self.tracks = [t for t in self.tracks if t in kept]

    def remove(self, tracks: list[Track]) -> None:
        gone = {t.id for t in tracks}
        self.tracks = [t for t in self.tracks if t.id not in gone]
