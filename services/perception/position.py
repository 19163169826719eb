"""Where a detection is: the paper's equations 1-3 and the better variants, in the camera's optical
frame. Pure (numpy).

- `paper`: eqs. 1-3 — the mean over every pixel of the box of (d/f)(u - (w-1)/2), (d/f)(v - (h-1)/2)
  and d. It estimates the centroid of what the box sees (background included), with the image
  centre standing in for the principal point. Pixels without a depth return (0) are left out.
- `band`: the calibrated principal point, and only pixels whose depth lies within a band around the
  near-half median of the box's central part (drops the background behind the object).
- `ours`: pixels on the object (the detector's quad — the marker face — or the band), their
  centroid moved from the visible surface to the object's centre by the class's half-extent, along
  the surface normal fitted to the depth points (or along the ray when there is no good plane).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from schemas.sensors import CameraIntrinsics
from services.domain.objects import BY_NAME, half_extent

from .detect import Detection

__all__ = ["Estimate", "METHODS", "estimate", "paper_position", "band_position", "our_position"]

METHODS = ("paper", "band", "ours")
BAND = 0.25  # m


@dataclasses.dataclass(frozen=True)
class Estimate:
    object_class: str
    point: tuple[float, float, float]  # optical frame (m)
    sigma: float  # 1-sigma (m), for the tracker
    pixels: int


def _grid(box: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray]:
    x0, y0, x1, y1 = box
    return np.meshgrid(np.arange(x0, x1, dtype=np.float32), np.arange(y0, y1, dtype=np.float32))


def paper_position(depth: np.ndarray, box: tuple[int, int, int, int], k: CameraIntrinsics) -> np.ndarray | None:
    x0, y0, x1, y1 = box
    d = depth[y0:y1, x0:x1]
    u, v = _grid(box)
    ok = d > 0
    if ok.sum() < 4:
        return None
    d, u, v = d[ok], u[ok], v[ok]
    cx, cy = (k.width - 1) / 2.0, (k.height - 1) / 2.0  # the paper's (w-1)/2, (h-1)/2
    return np.array([np.mean(d / k.fx * (u - cx)), np.mean(d / k.fy * (v - cy)), np.mean(d)])


def _band_mask(d: np.ndarray) -> np.ndarray | None:
    h, w = d.shape
    core = d[h // 4: h - h // 4 or h, w // 4: w - w // 4 or w]
    vals = core[core > 0]
    if vals.size < 4:
        vals = d[d > 0]
        if vals.size < 4:
            return None
    vals = np.sort(vals)
    ref = float(np.median(vals[: max(1, vals.size // 2)]))
    return (d > 0) & (np.abs(d - ref) < BAND)


def _backproject(d: np.ndarray, u: np.ndarray, v: np.ndarray, k: CameraIntrinsics) -> np.ndarray:
    return np.stack([(u - k.cx) / k.fx * d, (v - k.cy) / k.fy * d, d], axis=1)


def band_position(depth: np.ndarray, box: tuple[int, int, int, int], k: CameraIntrinsics) -> np.ndarray | None:
    x0, y0, x1, y1 = box
    d = depth[y0:y1, x0:x1]
    m = _band_mask(d)
    if m is None or m.sum() < 4:
        return None
    u, v = _grid(box)
    return _backproject(d[m], u[m], v[m], k).mean(axis=0)


def _quad_points(depth: np.ndarray, quad: np.ndarray, k: CameraIntrinsics) -> np.ndarray | None:
    import cv2

    h, w = depth.shape
    x0, y0 = np.clip(np.floor(quad.min(axis=0)).astype(int), 0, (w, h))
    x1, y1 = np.clip(np.ceil(quad.max(axis=0)).astype(int) + 1, 0, (w, h))
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None
    # shrink the quad toward its centre a little so that edge pixels (mixed depths) stay out
    c = quad.mean(axis=0)
    q = c + (quad - c) * 0.85
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillConvexPoly(mask, np.round((q - (x0, y0)) * 16).astype(np.int32), 1, cv2.LINE_8, 4)
    d = depth[y0:y1, x0:x1]
    m = (mask > 0) & (d > 0)
    if m.sum() < 6:
        return None
    med = float(np.median(d[m]))
    m &= np.abs(d - med) < 0.1 + 0.02 * med
    u, v = _grid((int(x0), int(y0), int(x1), int(y1)))
    return _backproject(d[m], u[m], v[m], k)


def our_position(depth: np.ndarray, det: Detection, k: CameraIntrinsics) -> tuple[np.ndarray, int] | None:
    pts = _quad_points(depth, det.quad, k) if det.quad is not None else None
    if pts is None:
        x0, y0, x1, y1 = det.box
        d = depth[y0:y1, x0:x1]
        m = _band_mask(d)
        if m is None or m.sum() < 4:
            return None
        u, v = _grid(det.box)
        pts = _backproject(d[m], u[m], v[m], k)
    centroid = pts.mean(axis=0)
    ray = centroid / np.linalg.norm(centroid)
    normal = -ray
    if len(pts) >= 20:
        sub = pts[:: max(1, len(pts) // 400)] - centroid
        _u, s, vt = np.linalg.svd(sub, full_matrices=False)
        n = vt[2]
        if s[1] > 1e-4 and s[2] < 0.25 * s[1]:  # a plane, not a line or a blob
            normal = n if np.dot(n, centroid) < 0 else -n  # toward the camera
            if np.dot(normal, -ray) < 0.05:  # edge-on: trust the ray
                normal = -ray
    if det.face is not None and det.object_class in BY_NAME:
        shift = half_extent(det.object_class, det.face)
    elif det.object_class in BY_NAME:
        w, dd, _h = BY_NAME[det.object_class].size
        shift = (w + dd) / 4.0
        normal = -ray
    else:
        shift = 0.0
    return centroid - normal * shift, len(pts)


def estimate(method: str, depth: np.ndarray, det: Detection, k: CameraIntrinsics) -> Estimate | None:
    if method == "paper":
        p = paper_position(depth, det.box, k)
        n = (det.box[2] - det.box[0]) * (det.box[3] - det.box[1])
    elif method == "band":
        p = band_position(depth, det.box, k)
        n = (det.box[2] - det.box[0]) * (det.box[3] - det.box[1])
    elif method == "ours":
        r = our_position(depth, det, k)
        p, n = (r[0], r[1]) if r is not None else (None, 0)
    else:
        raise ValueError(f"unknown position method {method!r}; use one of {', '.join(METHODS)}")
    if p is None or not np.isfinite(p).all():
        return None
    z = float(p[2])
    sigma = (0.03 + 0.01 * z) if method == "ours" else (0.08 + 0.03 * z)
    return Estimate(object_class=det.object_class, point=(float(p[0]), float(p[1]), float(p[2])), sigma=sigma,
                    pixels=int(n))
