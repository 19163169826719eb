"""Object detection behind one interface: `Detector.detect(bgr, intrinsics) -> list[Detection]`.

Two detectors, chosen by `make_detector(DetectorSpec)`:
- `aruco` (default, no weights): the simulator paints markers coding class and face (services/domain/objects.py).
  The box is the object's projected silhouette (its 8 corners through the marker's PnP pose), like
  a learned detector's box; the `quad` is the marker face, a mask of pixels on the object.
- `onnx`: a YOLOv5 (`[1, N, 5+C]`) or YOLOv8/11 (`[1, 4+C, N]`) export run by `cv2.dnn`, its model
  file and label list from configuration, labels mapped to ontology classes (unmapped: dropped).
  A real deployment needs this one, with a model trained on its site's objects.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from schemas.sensors import CameraIntrinsics
from services.domain.objects import BY_NAME, MARKER_DICT, from_marker, marker_black_side

from .errors import DetectorError

__all__ = ["Detection", "Detector", "ArucoDetector", "YoloOnnxDetector", "DetectorSpec", "make_detector",
           "yolo_postprocess"]


@dataclasses.dataclass(frozen=True)
class Detection:
    object_class: str
    score: float
    box: tuple[int, int, int, int]  # x0, y0, x1, y1 (pixels, x1/y1 exclusive)
    quad: np.ndarray | None = None  # 4x2 pixel corners of a region known to lie on the object
    face: int | None = None  # which side face the quad is on (fiducials only)

    def __eq__(self, other: object) -> bool:  # numpy fields: compare by value
        return isinstance(other, Detection) and (self.object_class, self.score, self.box, self.face) == (
            other.object_class, other.score, other.box, other.face)

    __hash__ = None  # type: ignore[assignment]


class Detector(Protocol):
    name: str

    def detect(self, bgr: np.ndarray, intrinsics: CameraIntrinsics) -> list[Detection]: ...


def _k(intr: CameraIntrinsics) -> np.ndarray:
    return np.array([[intr.fx, 0, intr.cx], [0, intr.fy, intr.cy], [0, 0, 1]], dtype=np.float64)


class ArucoDetector:
    name = "aruco"

    def __init__(self) -> None:
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self._det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, MARKER_DICT)), params)

    def detect(self, bgr: np.ndarray, intrinsics: CameraIntrinsics) -> list[Detection]:
        gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY) if bgr.ndim == 3 else bgr
        corners, ids, _rej = self._det.detectMarkers(gray)
        if ids is None:
            return []
        k = _k(intrinsics)
        h, w = gray.shape
        out = []
        for quad, mid in zip(corners, ids.ravel(), strict=True):
            hit = from_marker(int(mid))
            if hit is None:
                continue
            cls, face = hit
            q = quad.reshape(4, 2).astype(np.float64)
            box = self._silhouette(q, cls.name, face, k, w, h)
            out.append(Detection(object_class=cls.name, score=1.0, box=box, quad=q, face=face))
        return out

    @staticmethod
    def _silhouette(q: np.ndarray, cls: str, face: int, k: np.ndarray, w: int, h: int) -> tuple[int, int, int, int]:
        bw, bd, bh = BY_NAME[cls].size
        fw = bw if face % 2 == 1 else bd  # width of the face the marker is on
        hd = (bw if face % 2 == 0 else bd)  # depth of the box behind that face
        s = marker_black_side(fw, bh)
        obj = np.array([[-s / 2, s / 2, 0], [s / 2, s / 2, 0], [s / 2, -s / 2, 0], [-s / 2, -s / 2, 0]], np.float64)
        ok, rvec, tvec = cv2.solvePnP(obj, q, k, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        x0, y0 = q.min(axis=0)
        x1, y1 = q.max(axis=0)
        if ok:
            box3 = np.array([[sx * fw / 2, sy * bh / 2, -dz * hd] for sx in (-1, 1) for sy in (-1, 1) for dz in (0, 1)])
            pts, _ = cv2.projectPoints(box3, rvec, tvec, k, None)
            pts = pts.reshape(-1, 2)
            if np.isfinite(pts).all():
                x0, y0 = pts.min(axis=0)
                x1, y1 = pts.max(axis=0)
        return (max(0, int(np.floor(x0))), max(0, int(np.floor(y0))), min(w, int(np.ceil(x1)) + 1),
                min(h, int(np.ceil(y1)) + 1))


def yolo_postprocess(out: np.ndarray, n_labels: int, scale: tuple[float, float], conf: float,
                     nms: float) -> list[tuple[int, float, tuple[float, float, float, float]]]:
    """Raw YOLO output -> (label index, score, (x0, y0, x1, y1) in original pixels) after NMS.

    YOLOv5 layout `[1, N, 5 + C]` (cx, cy, w, h, objectness, class scores); YOLOv8/11 layout
    `[1, 4 + C, N]` (no objectness). `scale` = (original width / input width, original height / input height).
    """
    a = np.asarray(out, dtype=np.float32)
    if a.ndim == 3:
        a = a[0]
    if a.ndim != 2:
        raise DetectorError(f"YOLO output of shape {np.shape(out)}: expected [1, N, 5+C] or [1, 4+C, N]")
    if a.shape[1] == 5 + n_labels and a.shape[0] != 4 + n_labels:
        boxes, scores = a[:, :4], a[:, 4:5] * a[:, 5:]
    elif a.shape[0] == 4 + n_labels:
        a = a.T
        boxes, scores = a[:, :4], a[:, 4:]
    elif a.shape[1] == 4 + n_labels:
        boxes, scores = a[:, :4], a[:, 4:]
    else:
        raise DetectorError(f"YOLO output of shape {a.shape} does not fit {n_labels} labels")
    label = scores.argmax(axis=1)
    score = scores[np.arange(len(scores)), label]
    keep = score >= conf
    if not keep.any():
        return []
    boxes, label, score = boxes[keep], label[keep], score[keep]
    sx, sy = scale
    x0 = (boxes[:, 0] - boxes[:, 2] / 2) * sx
    y0 = (boxes[:, 1] - boxes[:, 3] / 2) * sy
    ww, hh = boxes[:, 2] * sx, boxes[:, 3] * sy
    rects = [(float(a_), float(b_), float(c_), float(d_)) for a_, b_, c_, d_ in zip(x0, y0, ww, hh, strict=True)]
    idx = cv2.dnn.NMSBoxesBatched(rects, score.tolist(), label.tolist(), conf, nms)
    out_: list[tuple[int, float, tuple[float, float, float, float]]] = []
    for i in np.asarray(idx).ravel():
        x, y, bw, bh = rects[int(i)]
        out_.append((int(label[i]), float(score[i]), (x, y, x + bw, y + bh)))
    out_.sort(key=lambda t: -t[1])
    return out_


class YoloOnnxDetector:
    """A YOLO ONNX export through cv2.dnn; labels are mapped to ontology classes by `class_map`."""

    name = "onnx"

    def __init__(self, model: Path, labels: tuple[str, ...], class_map: Mapping[str, str], *,
                 input_size: tuple[int, int] = (640, 480), conf: float = 0.25, nms: float = 0.45) -> None:
        if not model.is_file():
            raise DetectorError(f"ONNX model {model} does not exist; set detector.model in the perception config")
        if not labels:
            raise DetectorError("an ONNX detector needs its label list (detector.labels)")
        unknown = sorted(set(class_map) - set(labels))
        if unknown:
            raise DetectorError(f"class_map names labels the model does not have: {', '.join(unknown)}")
        bad = sorted(c for c in class_map.values() if c not in BY_NAME)
        if bad:
            raise DetectorError(f"class_map maps to classes perception does not know: {', '.join(bad)}")
        try:
            self.net = cv2.dnn.readNetFromONNX(str(model))
        except cv2.error as exc:
            raise DetectorError(f"cv2.dnn cannot read {model}: {str(exc).strip().splitlines()[-1]}") from None
        self.labels, self.class_map = labels, dict(class_map)
        self.input_size, self.conf, self.nms = input_size, conf, nms

    def preprocess(self, bgr: np.ndarray) -> np.ndarray:
        return cv2.dnn.blobFromImage(bgr, 1.0 / 255.0, self.input_size, swapRB=True, crop=False)

    def detect(self, bgr: np.ndarray, intrinsics: CameraIntrinsics) -> list[Detection]:
        self.net.setInput(self.preprocess(bgr))
        out = self.net.forward()
        h, w = bgr.shape[:2]
        scale = (w / self.input_size[0], h / self.input_size[1])
        dets = []
        for li, score, (x0, y0, x1, y1) in yolo_postprocess(out, len(self.labels), scale, self.conf, self.nms):
            cls = self.class_map.get(self.labels[li])
            if cls is None:
                continue
            box = (max(0, int(x0)), max(0, int(y0)), min(w, int(np.ceil(x1))), min(h, int(np.ceil(y1))))
            if box[2] > box[0] and box[3] > box[1]:
                dets.append(Detection(object_class=cls, score=score, box=box))
        return dets


@dataclasses.dataclass(frozen=True)
class DetectorSpec:
    kind: str = "aruco"  # aruco | onnx
    model: Path | None = None
    labels: tuple[str, ...] = ()
    class_map: tuple[tuple[str, str], ...] = ()  # (model label, ontology class)
    input_size: tuple[int, int] = (640, 480)
    conf: float = 0.25

    @staticmethod
    def from_json(path: Path) -> DetectorSpec:
        """`{"kind": "onnx", "model": "yolo.onnx", "labels": [...] | "labels.txt", "class_map": {label: Class}}`;
        relative paths are relative to the JSON file."""
        try:
            raw = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise DetectorError(f"cannot read detector config {path}: {exc}") from None
        base = path.parent
        labels = raw.get("labels", [])
        if isinstance(labels, str):
            labels = [ln.strip() for ln in (base / labels).read_text(encoding="utf-8").splitlines() if ln.strip()]
        model = raw.get("model")
        return DetectorSpec(kind=raw.get("kind", "aruco"), model=(base / model) if model else None,
                            labels=tuple(labels), class_map=tuple(sorted(raw.get("class_map", {}).items())),
                            input_size=(int(raw.get("input_size", (640, 480))[0]), int(raw.get("input_size", (640, 480))[1])),
                            conf=float(raw.get("conf", 0.25)))


def make_detector(spec: DetectorSpec) -> Detector:
    if spec.kind == "aruco":
        return ArucoDetector()
    if spec.kind == "onnx":
        if spec.model is None:
            raise DetectorError("detector kind onnx needs a model path")
        return YoloOnnxDetector(spec.model, spec.labels, dict(spec.class_map), input_size=spec.input_size,
                                conf=spec.conf)
    raise DetectorError(f"unknown detector kind {spec.kind!r}: use aruco or onnx")
