from __future__ import annotations

import json
from pathlib import Path

import pytest

from services.common.zconfig import ConfigError, ZenohSettings, build_config, parse_override


def _get(conf: object, key: str) -> object:
    return json.loads(conf.get_json(key))  # type: ignore[attr-defined]


def test_defaults_turn_multicast_off() -> None:
    conf = build_config(ZenohSettings())
    assert _get(conf, "scouting/multicast/enabled") is False
    assert _get(conf, "mode") == "peer"


def test_flags_and_overrides_layer_in_order(tmp_path: Path) -> None:
    f = tmp_path / "z.json5"
    f.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:1"] }, transport: { link: { tx: { lease: 5000 } } } }')
    s = ZenohSettings(mode="client", config_file=f, connect=("tcp/127.0.0.1:2",),
                      overrides=(parse_override("transport/link/tx/lease:2000"),))
    conf = build_config(s)
    assert _get(conf, "connect/endpoints") == ["tcp/127.0.0.1:2"]
    assert _get(conf, "transport/link/tx/lease") == 2000
    assert _get(conf, "scouting/multicast/enabled") is False


@pytest.mark.parametrize("bad", ["nokey", ":1", "a:"])
def test_bad_override(bad: str) -> None:
    with pytest.raises(ConfigError, match="KEY:VALUE"):
        parse_override(bad)


def test_bad_settings_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="mode"):
        ZenohSettings(mode="mesh")
    with pytest.raises(ConfigError, match="endpoint"):
        ZenohSettings(listen=("127.0.0.1:7447",))
    with pytest.raises(ConfigError, match="does not exist"):
        build_config(ZenohSettings(config_file=tmp_path / "nope.json5"))
    with pytest.raises(ConfigError, match="zenoh config"):
        build_config(ZenohSettings(overrides=(("no/such/key", "1"),)))


def test_a_free_port_is_not_one_just_given_out(monkeypatch: pytest.MonkeyPatch) -> None:
    # the OS may offer a port again until whoever got it binds it: the second ask must not get it
    import socket

    from services.common import zconfig

    offered = iter([41001, 41001, 41001, 41002])

    class FakeSocket:
        def __init__(self, *_a: object) -> None:
            self.port = next(offered)

        def __enter__(self) -> FakeSocket:
            return self

        def __exit__(self, *_a: object) -> None:
            return None

        def bind(self, _addr: object) -> None:
            return None

        def getsockname(self) -> tuple[str, int]:
            return ("127.0.0.1", self.port)

    monkeypatch.setattr(zconfig, "_HANDED", zconfig.collections.deque(maxlen=256))
    monkeypatch.setattr(socket, "socket", FakeSocket)
    assert [zconfig.free_port(), zconfig.free_port()] == [41001, 41002]


def test_free_ports_asked_back_to_back_are_distinct() -> None:
    from services.common.zconfig import free_port

    ports = [free_port() for _ in range(200)]
    assert len(set(ports)) == 200
