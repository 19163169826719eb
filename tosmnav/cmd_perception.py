"""`tosmnav perception`: the perception service (objects, door states, blocked places)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["register", "cmd_perception"]


def register(sub: Any, zenoh_args: Callable[..., None]) -> None:
    p = sub.add_parser("perception", help="run the perception service for some robots")
    zenoh_args(p)
    p.add_argument("--robots", default="",
                   help="comma-separated robots whose sensors to process (default: every robot that publishes)")
    p.add_argument("--method", choices=("ours", "band", "paper"), default="ours",
                   help="object position estimator (paper = the paper's equations 1-3)")
    p.add_argument("--detector", type=Path, default=None,
                   help="detector config JSON (default: the ArUco fiducial detector; see services/perception/README.md)")
    p.set_defaults(func=cmd_perception)


def cmd_perception(args: argparse.Namespace) -> int:
    import dataclasses

    from schemas import Keys
    from services.common.lifecycle import run_service
    from services.perception.adapter import perception_setup
    from services.perception.core import PerceptionConfig
    from services.perception.detect import DetectorSpec, make_detector
    from tosmnav.commands import settings_from

    spec = DetectorSpec.from_json(args.detector) if args.detector else DetectorSpec()
    make_detector(spec)  # fail now, with the reason, rather than on the first frame
    robots = tuple(r for r in args.robots.split(",") if r)
    cfg = dataclasses.replace(PerceptionConfig(), method=args.method)
    keys = Keys(args.namespace)
    return run_service("perception", settings_from(args), keys,
                       perception_setup(keys, robots, cfg, detector=lambda: make_detector(spec)))
