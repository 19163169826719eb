"""Secrets are written for their owner only: keys, passwords and every identity's config mode 0600,
their folders 0700, whether or not the passwords were generated; and the plain router config that
ships listens on loopback."""

from __future__ import annotations

import stat
from pathlib import Path

from tosmnav.cmd_deploy import write_secure_configs
from tosmnav.deploy.certs import SiteCerts, write_secret

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"


def _mode(p: Path) -> int:
    return stat.S_IMODE(p.stat().st_mode)


def test_certificates_and_credentials_are_owner_only(site_certs: SiteCerts) -> None:
    d = site_certs.directory
    assert _mode(d) == 0o700
    assert _mode(d / "credentials.txt") == 0o600 and _mode(d / "ca.key") == 0o600
    assert all(_mode(k) == 0o600 for k in d.glob("*.key"))


def test_configs_without_generated_passwords_are_owner_only_too(tmp_path: Path, site_certs: SiteCerts) -> None:
    for auth in ("usrpwd", "mtls"):
        out = tmp_path / auth
        files = write_secure_configs(site_certs.directory, out, auth=auth, listen=["tls/0.0.0.0:7447"],
                                     connect=["tls/site-router:7447"])
        assert _mode(out) == 0o700
        identities = [f for f in files if f.name != "router.json5"]
        assert identities and all(_mode(f) == 0o600 for f in identities), [(f.name, oct(_mode(f))) for f in files]


def test_a_secret_rewritten_over_a_readable_file_becomes_owner_only(tmp_path: Path) -> None:
    f = tmp_path / "s.txt"
    f.write_text("old")
    f.chmod(0o644)
    write_secret(f, "new")
    assert f.read_text() == "new" and _mode(f) == 0o600


def test_the_shipped_plain_router_listens_on_loopback() -> None:
    from services.common.zconfig import ZenohSettings, build_config

    conf = build_config(ZenohSettings(mode="router", config_file=DEPLOY / "zenoh" / "router.json5"))
    assert conf.get_json("listen/endpoints") == '["tcp/127.0.0.1:7447"]'


def test_a_service_told_nothing_listens_on_loopback_and_a_file_or_flag_wins() -> None:
    from services.common.zconfig import ZenohSettings, build_config

    assert build_config(ZenohSettings()).get_json("listen/endpoints") == '["tcp/127.0.0.1:0"]'
    assert build_config(ZenohSettings(connect=("tcp/127.0.0.1:7447",))).get_json("listen/endpoints") == \
        '["tcp/127.0.0.1:0"]'
    assert build_config(ZenohSettings(listen=("tcp/0.0.0.0:7000",))).get_json("listen/endpoints") == \
        '["tcp/0.0.0.0:7000"]'
    assert build_config(ZenohSettings(overrides=(("listen/endpoints", '["tcp/0.0.0.0:7001"]'),))).get_json(
        "listen/endpoints") == '["tcp/0.0.0.0:7001"]'
