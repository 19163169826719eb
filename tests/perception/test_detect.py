"""Detectors: ArUco on rendered frames; the ONNX loader on a tiny model written in the test; YOLO
post-processing on synthetic v5 / v8 tensors; configuration errors with their reasons."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from schemas.sensors import Pose
from services.perception.detect import ArucoDetector, DetectorSpec, make_detector, yolo_postprocess
from services.perception.errors import DetectorError
from services.robot_gateway.sim.sensors import DEFAULT_INTRINSICS, SimBox, WorldView, render_arrays
from tests.perception.tiny_onnx import tiny_yolo

LABELS = ("chair", "potted plant", "person")
MAP = {"chair": "Chair", "potted plant": "PottedPlant"}


def test_aruco_finds_class_and_face() -> None:
    world = WorldView(boxes=(SimBox(name="a", object_class="Cabinet", x=3.0, y=0.0, z=0.6, w=0.8, d=0.5, h=1.2),
                             SimBox(name="b", object_class="TrashCan", x=4.0, y=-1.2, z=0.35, w=0.4, d=0.4, h=0.7)))
    img, _d = render_arrays(world, Pose(x=0.0, y=0.0), DEFAULT_INTRINSICS, np.random.default_rng(0))
    dets = sorted(ArucoDetector().detect(img, DEFAULT_INTRINSICS), key=lambda d: d.object_class)
    assert [(d.object_class, d.face) for d in dets] == [("Cabinet", 2), ("TrashCan", 2)]
    cab = dets[0]
    # the silhouette box contains the marker quad and is wider than it (the whole face shows)
    x0, y0, x1, y1 = cab.box
    assert cab.quad is not None
    assert x0 <= cab.quad[:, 0].min() and cab.quad[:, 0].max() <= x1 and (x1 - x0) > 1.2 * np.ptp(cab.quad[:, 0])


@pytest.fixture
def tiny(tmp_path: Path) -> Path:
    p = tmp_path / "tiny.onnx"
    p.write_bytes(tiny_yolo(64, 48, len(LABELS)))
    (tmp_path / "labels.txt").write_text("\n".join(LABELS) + "\n")
    (tmp_path / "detector.json").write_text(json.dumps({"kind": "onnx", "model": "tiny.onnx", "labels": "labels.txt",
                                                        "class_map": MAP, "input_size": [64, 48], "conf": 0.5}))
    return tmp_path / "detector.json"


def test_onnx_detector_loads_and_maps_classes(tiny: Path) -> None:
    det = make_detector(DetectorSpec.from_json(tiny))
    img = np.full((480, 640, 3), 128, np.uint8)
    img[100:200, 100:200] = (0, 0, 255)  # red -> label 0 "chair"
    img[300:380, 400:500] = (0, 255, 0)  # green -> "potted plant"
    img[20:90, 500:600] = (255, 0, 0)  # blue -> "person": not an ontology class, dropped
    dets = det.detect(img, DEFAULT_INTRINSICS)
    assert {d.object_class for d in dets} == {"Chair", "PottedPlant"}
    for d in dets:
        cx, cy = (d.box[0] + d.box[2]) / 2, (d.box[1] + d.box[3]) / 2
        if d.object_class == "Chair":
            assert 100 <= cx <= 200 and 100 <= cy <= 200
        else:
            assert 400 <= cx <= 500 and 300 <= cy <= 380


def test_onnx_config_errors(tmp_path: Path, tiny: Path) -> None:
    with pytest.raises(DetectorError, match="does not exist"):
        make_detector(DetectorSpec(kind="onnx", model=tmp_path / "none.onnx", labels=LABELS))
    with pytest.raises(DetectorError, match="does not know: Sofa2"):
        make_detector(DetectorSpec(kind="onnx", model=tiny.parent / "tiny.onnx", labels=LABELS,
                                   class_map=(("chair", "Sofa2"),)))
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(DetectorError, match="cv2.dnn cannot read"):
        make_detector(DetectorSpec(kind="onnx", model=bad, labels=LABELS))
    with pytest.raises(DetectorError, match="unknown detector kind"):
        make_detector(DetectorSpec(kind="hog"))


def test_postprocess_v5_and_v8_layouts() -> None:
    n = 3  # labels
    v5 = np.zeros((1, 4, 5 + n), np.float32)
    v5[0, 0] = [50, 40, 20, 10, 0.9, 0.1, 0.8, 0.1]  # label 1, score 0.72
    v5[0, 1] = [52, 41, 20, 10, 0.9, 0.1, 0.7, 0.1]  # overlaps the first: suppressed
    v5[0, 2] = [10, 10, 4, 4, 0.2, 0.9, 0.0, 0.0]  # score 0.18 < conf
    v5[0, 3] = [52, 41, 20, 10, 0.9, 0.9, 0.0, 0.0]  # same place, other label: kept (NMS per class)
    out = yolo_postprocess(v5, n, (2.0, 1.0), 0.25, 0.45)
    assert [(li, round(s, 2)) for li, s, _b in out] == [(0, 0.81), (1, 0.72)]
    assert out[1][2] == pytest.approx((80.0, 35.0, 120.0, 45.0))
    v8 = np.transpose(np.concatenate([v5[:, :, :4], v5[:, :, 5:]], axis=2), (0, 2, 1))  # [1, 4+C, N]
    out8 = yolo_postprocess(v8, n, (1.0, 1.0), 0.25, 0.45)
    # no objectness in v8: the low-objectness box of label 0 now scores 0.9 and survives
    assert [(li, round(s, 2)) for li, s, _b in out8] == [(0, 0.9), (0, 0.9), (1, 0.8)]
    with pytest.raises(DetectorError, match="does not fit"):
        yolo_postprocess(np.zeros((1, 7, 7)), 5, (1.0, 1.0), 0.25, 0.45)
