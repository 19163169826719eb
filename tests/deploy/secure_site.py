"""A secure site for tests: certificates made here with openssl, a TLS router with ACL and the
real knowledge and planner services as authenticated clients, all on loopback."""

from __future__ import annotations

import json
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
import zenoh

from schemas import Keys
from tests.conftest import free_port
from tests.system.procs import spawn, stop, wait_alive
from tosmnav.cmd_deploy import write_secure_configs
from tosmnav.deploy.certs import SiteCerts, make_certs
from tosmnav.deploy.security import Auth, CertPaths, client_config

KEYS = Keys("tosm")


class SecureSite:
    def __init__(self, root: Path, auth: Auth, certs: SiteCerts) -> None:
        self.root = root
        self.auth = auth
        self.certs = certs
        self.endpoint = f"tls/localhost:{free_port()}"
        self.confs = root / f"zenoh-{auth.value}"
        pw = {i: certs.password(i) for i in certs.identities} if auth is Auth.USRPWD else None
        write_secure_configs(certs.directory, self.confs, auth=auth.value, listen=[self.endpoint],
                             connect=[self.endpoint], passwords=pw)

    def client_conf(self, identity: str, *, password: str | None = None, with_cert: bool = True,
                    wait: bool = False) -> Any:
        """An in-process client's config; `exit_on_failure` so a refused handshake raises at once."""
        pw = password if password is not None else (
            self.certs.password(identity) if self.auth is Auth.USRPWD else None)
        d = client_config(CertPaths(directory=self.certs.directory), identity, connect=[self.endpoint],
                          auth=self.auth, password=pw)
        d["connect"].update(exit_on_failure=True, timeout_ms=30000 if wait else 5000)
        if not with_cert:
            d["transport"]["link"]["tls"] = {"root_ca_certificate": str(self.certs.ca)}
            d["transport"].pop("auth", None)
        return zenoh.Config.from_json5(json.dumps(d))

    @contextmanager
    def session(self, identity: str, **kw: Any) -> Iterator[Any]:
        with zenoh.open(self.client_conf(identity, **kw)) as s:
            yield s

    @contextmanager
    def running(self, services: tuple[str, ...] = ("knowledge",), store: Path | None = None) -> Iterator[None]:
        # the router's endpoint comes from its config file (no --listen)
        procs = [spawn("router", "--config", str(self.confs / "router.json5"))]
        try:
            for svc in services:
                extra = ["--store", str(store)] if svc == "knowledge" and store else []
                procs.append(spawn(svc, "--config", str(self.confs / f"{svc}.json5"), *extra))
            with self.session("admin", wait=True) as s:
                for svc, proc in zip(services, procs[1:], strict=True):
                    wait_alive(s, KEYS, svc, proc=proc)
            yield
        finally:
            outs = [stop(p) for p in reversed(procs)]
            for code, out in outs:
                assert code == 0, out[-2000:]


def need_openssl() -> None:
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed: the security tests make their certificates with it")
    subprocess.run(["openssl", "version"], check=True, capture_output=True)


@pytest.fixture(scope="session")
def site_certs(tmp_path_factory: pytest.TempPathFactory) -> SiteCerts:
    need_openssl()
    return make_certs(tmp_path_factory.mktemp("certs"))
