"""A tiny YOLOv8-layout ONNX model written byte by byte (no `onnx` package is installed; ONNX is
protobuf, whose wire format is a few lines). Each input pixel is an anchor: box channels are a
constant grid (cx, cy, 8, 8); class scores are linear in the pixel's RGB, so a red patch scores
label 0, green label 1, blue label 2."""

from __future__ import annotations

import numpy as np


def _varint(n: int) -> bytes:
    n &= (1 << 64) - 1
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _f(field: int, value: int | bytes | str) -> bytes:
    if isinstance(value, int):
        return _varint(field << 3) + _varint(value)
    data = value.encode() if isinstance(value, str) else value
    return _varint(field << 3 | 2) + _varint(len(data)) + data


def _tensor(name: str, arr: np.ndarray) -> bytes:
    dt = {np.dtype(np.float32): 1, np.dtype(np.int64): 7}[arr.dtype]
    return b"".join(_f(1, int(d)) for d in arr.shape) + _f(2, dt) + _f(8, name) + _f(9, arr.tobytes())


def _value_info(name: str, shape: tuple[int, ...]) -> bytes:
    dims = b"".join(_f(1, _f(1, d)) for d in shape)
    return _f(1, name) + _f(2, _f(1, _f(1, 1) + _f(2, dims)))


def _node(op: str, inputs: list[str], outputs: list[str], name: str) -> bytes:
    return b"".join(_f(1, i) for i in inputs) + b"".join(_f(2, o) for o in outputs) + _f(3, name) + _f(4, op)


def tiny_yolo(width: int = 64, height: int = 48, labels: int = 3) -> bytes:
    c = 4 + labels
    w = np.zeros((c, 3, 1, 1), np.float32)
    for k in range(labels):
        w[4 + k, :, 0, 0] = -1.0
        w[4 + k, k % 3, 0, 0] = 2.0
    b = np.zeros(c, np.float32)
    b[4:] = -0.3
    grid = np.zeros((1, c, height, width), np.float32)
    grid[0, 0] = np.arange(width, dtype=np.float32)[None, :] + 0.5
    grid[0, 1] = np.arange(height, dtype=np.float32)[:, None] + 0.5
    grid[0, 2:4] = 8.0
    shape = np.array([1, c, -1], np.int64)
    graph = (_f(1, _node("Conv", ["images", "W", "B"], ["conv"], "conv0"))
             + _f(1, _node("Add", ["conv", "G"], ["sum"], "add0"))
             + _f(1, _node("Reshape", ["sum", "S"], ["output0"], "reshape0"))
             + _f(2, "tiny_yolo")
             + _f(5, _tensor("W", w)) + _f(5, _tensor("B", b)) + _f(5, _tensor("G", grid)) + _f(5, _tensor("S", shape))
             + _f(11, _value_info("images", (1, 3, height, width)))
             + _f(12, _value_info("output0", (1, c, height * width))))
    return _f(1, 7) + _f(2, "tosmnav-test") + _f(7, graph) + _f(8, _f(1, "") + _f(2, 13))


