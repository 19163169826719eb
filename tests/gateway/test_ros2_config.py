"""The ROS 2 config file: TOML and JSON give the same settings, a robot's table overrides the
defaults, and every mistake is one Ros2Error that names the file and the setting."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from services.robot_gateway.ros2 import Convention, Ros2Error, load_site, site_from_dict
from tests.conftest import free_port

ROOT = Path(__file__).resolve().parents[2]
DATA = {"defaults": {"distro": "iron", "domain": 3, "frame_id": "world"},
        "robots": {"kirobot1": {"namespace": "/fleet/k1", "floor_frames": {"2": "map2"}},
                   "kirobot2": {"domain": 5, "convention": "zenoh-bridge-ros2dds"}},
        "rmf": {"floors": {"1": "G"}, "timeout": 5}}


def test_toml_and_json_say_the_same(tmp_path: Path) -> None:
    (tmp_path / "r.json").write_text(json.dumps(DATA))
    (tmp_path / "r.toml").write_text(
        '[defaults]\ndistro = "iron"\ndomain = 3\nframe_id = "world"\n'
        '[robots.kirobot1]\nnamespace = "/fleet/k1"\nfloor_frames = { "2" = "map2" }\n'
        '[robots.kirobot2]\ndomain = 5\nconvention = "zenoh-bridge-ros2dds"\n'
        '[rmf]\nfloors = { "1" = "G" }\ntimeout = 5\n')
    a, b = load_site(tmp_path / "r.json"), load_site(tmp_path / "r.toml")
    assert a == b
    k1, k2, k3 = a.for_robot("kirobot1"), a.for_robot("kirobot2"), a.for_robot("kirobot3")
    assert (k1.namespace, k1.domain, k1.distro, k1.frame(2), k1.frame(1), k1.frame(None)) == \
        ("/fleet/k1", 3, "iron", "map2", "world", "world")
    assert (k2.namespace, k2.domain, k2.convention) == ("/kirobot2", 5, Convention.BRIDGE)
    assert (k3.namespace, k3.domain) == ("/kirobot3", 3)  # not in the file: the defaults
    assert (k1.rmf.level(1), k1.rmf.level(2), k1.rmf.floor_of("G"), k1.rmf.floor_of("L2"), k1.rmf.timeout) == \
        ("G", "L2", "1", "2", 5)


def test_the_shipped_example_loads() -> None:
    site = load_site(ROOT / "docs/ros2-robots.toml")
    assert site.for_robot("kirobot1").frame(2) == "map_floor2"
    assert site.for_robot("kirobot1").rmf.enabled


@pytest.mark.parametrize("data, words", [
    ({"robots": {"k": {"domian": 1}}}, ["robots.k", "unknown setting domian", "known:"]),
    ({"robotz": {}}, ["unknown section robotz"]),
    ({"defaults": {"distro": "rolling-ish"}}, ["defaults", "distro 'rolling-ish'"]),
    ({"defaults": {"domain": 300}}, ["outside 0..232"]),
    ({"defaults": {"domain": "0"}}, ["defaults.domain: a number"]),
    ({"robots": {"k": {"namespace": "k"}}}, ["starts with '/'"]),
    ({"robots": {"k": {"convention": "dds"}}}, ["convention: 'dds'"]),
    ({"rmf": {"timeout": 0}}, ["rmf.timeout must be positive"]),
    ({"rmf": {"lifs": {}}}, ["[rmf] has unknown setting lifs"]),
    ([1, 2], ["the top level is a table"]),
])
def test_mistakes_are_named(data: object, words: list[str]) -> None:
    with pytest.raises(Ros2Error) as e:
        site_from_dict(data, "x.toml")
    for w in words:
        assert w in e.value.message, e.value.message


def test_unreadable_or_wrong_kind_of_file(tmp_path: Path) -> None:
    with pytest.raises(Ros2Error, match="cannot read the ROS 2 config"):
        load_site(tmp_path / "missing.toml")
    (tmp_path / "r.yaml").write_text("a: 1")
    with pytest.raises(Ros2Error, match="a .toml or .json file"):
        load_site(tmp_path / "r.yaml")
    (tmp_path / "bad.toml").write_text("[defaults\n")
    with pytest.raises(Ros2Error, match="not valid TOML"):
        load_site(tmp_path / "bad.toml")


def test_the_cli_says_a_bad_config_in_one_line(tmp_path: Path) -> None:
    (tmp_path / "r.toml").write_text('[robots.kirobot1]\nnamspace = "/k"\n')
    out = subprocess.run([sys.executable, "-m", "tosmnav", "gateway", "--driver", "ros2", "--ros2-config",
                          str(tmp_path / "r.toml"), "--connect", f"tcp/127.0.0.1:{free_port()}"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode != 0
    assert "Traceback" not in out.stderr
    assert "unknown setting namspace" in out.stderr and str(tmp_path / "r.toml") in out.stderr, out.stderr
    out = subprocess.run([sys.executable, "-m", "tosmnav", "gateway", "--ros2-config", str(tmp_path / "r.toml"),
                          "--connect", f"tcp/127.0.0.1:{free_port()}"], capture_output=True, text=True, timeout=120)
    assert out.returncode != 0 and "--ros2-config is for --driver ros2" in out.stderr, out.stderr
