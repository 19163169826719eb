"""Certificates for a site, made with openssl: a private CA, a router certificate and one client
certificate per identity (the certificate's CN is the identity the router's ACL knows), plus a
`user:password` dictionary for routers that authenticate by password.

For tests and first deployments. A production site should bring certificates from its own CA; the
layout of the directory (`ca.pem`, `<name>.pem`, `<name>.key`) is all the configs rely on.
"""

from __future__ import annotations

import dataclasses
import os
import secrets
import subprocess
from collections.abc import Sequence
from pathlib import Path

from schemas import ErrorCode, TosmError

__all__ = ["CertError", "SiteCerts", "make_certs", "IDENTITIES", "ROUTER_NAME"]

#: Who may connect: services (a knowledge read replica is its own identity: it reads, never writes),
#: robots' gateways, perception, the fleet dispatcher, administrators, fleet operators (submit and
#: cancel tasks) and read-only clients.
IDENTITIES: tuple[str, ...] = ("knowledge", "knowledge-replica", "planner", "perception", "gateway", "dispatcher",
                               "admin", "operator", "reader")
ROUTER_NAME = "router"


class CertError(TosmError):
    code = ErrorCode.INTERNAL


@dataclasses.dataclass(frozen=True, kw_only=True)
class SiteCerts:
    directory: Path
    identities: tuple[str, ...]

    @property
    def ca(self) -> Path:
        return self.directory / "ca.pem"

    def cert(self, name: str) -> Path:
        return self.directory / f"{name}.pem"

    def key(self, name: str) -> Path:
        return self.directory / f"{name}.key"

    @property
    def credentials(self) -> Path:
        """`user:password` lines, one per identity (the router's usrpwd dictionary)."""
        return self.directory / "credentials.txt"

    def password(self, name: str) -> str:
        for line in self.credentials.read_text().splitlines():
            user, _, pw = line.partition(":")
            if user == name:
                return pw
        raise CertError(f"no password for {name!r} in {self.credentials}", ErrorCode.NOT_FOUND)


def _openssl(args: Sequence[str], cwd: Path) -> None:
    try:
        proc = subprocess.run(["openssl", *args], cwd=cwd, capture_output=True, text=True, timeout=60, check=False)
    except FileNotFoundError:
        raise CertError("openssl is not installed: install it (apt-get install openssl) to make certificates",
                        ErrorCode.UNAVAILABLE) from None
    if proc.returncode != 0:
        raise CertError(f"openssl {' '.join(args[:2])} failed: {proc.stderr.strip()[-500:]}")


def _ext(path: Path, sans: Sequence[str]) -> Path:
    alt = ",".join(sans)
    path.write_text("basicConstraints=CA:FALSE\nkeyUsage=digitalSignature,keyEncipherment\n"
                    "extendedKeyUsage=serverAuth,clientAuth\n" + (f"subjectAltName={alt}\n" if alt else ""))
    return path


def _leaf(d: Path, name: str, sans: Sequence[str], days: int) -> None:
    _openssl(["req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
              "-keyout", f"{name}.key", "-out", f"{name}.csr", "-subj", f"/CN={name}"], d)
    ext = _ext(d / f"{name}.ext", sans)
    _openssl(["x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
              "-out", f"{name}.pem", "-days", str(days), "-sha256", "-extfile", ext.name], d)
    (d / f"{name}.csr").unlink()
    ext.unlink()
    (d / f"{name}.key").chmod(0o600)


def write_secret(path: Path, text: str) -> None:
    """Write a file only its owner can read, with that mode from its creation (no readable window)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    path.chmod(0o600)  # an existing file keeps its old mode through os.open


def make_certs(directory: Path, *, router_sans: Sequence[str] = ("DNS:localhost", "IP:127.0.0.1"),
               identities: Sequence[str] = IDENTITIES, days: int = 825) -> SiteCerts:
    """Write a CA, `router.pem` (valid for `router_sans`, e.g. `IP:10.0.0.1`, `DNS:site-a`) and one
    client certificate and password per identity into `directory`. Existing files are replaced."""
    for name in identities:
        if not name.replace("-", "").replace("_", "").isalnum() or name == ROUTER_NAME:
            raise CertError(f"identity {name!r} must be a plain name other than {ROUTER_NAME!r}", ErrorCode.BAD_REQUEST)
    for san in router_sans:
        if not san.startswith(("DNS:", "IP:")):
            raise CertError(f"subject alternative name {san!r} must start with DNS: or IP:", ErrorCode.BAD_REQUEST)
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True, mode=0o700)
    d.chmod(0o700)  # keys and passwords live here: owner only, also when the folder existed
    _openssl(["req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
              "-keyout", "ca.key", "-out", "ca.pem", "-days", str(days), "-subj", "/CN=tosmnav-site-ca"], d)
    (d / "ca.key").chmod(0o600)
    _leaf(d, ROUTER_NAME, router_sans, days)
    for name in identities:
        _leaf(d, name, (), days)
    creds = d / "credentials.txt"
    write_secret(creds, "".join(f"{n}:{secrets.token_urlsafe(18)}\n" for n in identities))
    return SiteCerts(directory=d, identities=tuple(identities))
