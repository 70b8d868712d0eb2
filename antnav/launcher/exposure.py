"""Where the world listens, and what the launcher's own processes need to reach it.

By default the world listens on a loopback port only. ``--listen ENDPOINT`` exposes it (to
robots on other hosts); a non-loopback endpoint then needs ``--secure`` (per-robot credentials
and access control, :mod:`antnav.base.security`) or an explicit ``--insecure``. docs/SECURITY.md.
"""

from __future__ import annotations

import argparse
import errno
import ipaddress
import socket
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from antnav.base.protocol import Keys
from antnav.base.security import Provisioned, SecurityError, TlsFiles, provision
from antnav.base.transport import free_port, is_loopback

PROTOCOLS = ("tcp", "tls")
DEFAULT_SPARE_IDS = 4  # robots that may attach later, beyond --robots, with their own ids


class ExposureError(ValueError):
    """A --listen/--secure combination that cannot be run; the message says why."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("network exposure and access control (docs/SECURITY.md)")
    g.add_argument("--listen", default=None, metavar="ENDPOINT",
                   help="where the world listens, e.g. tcp/0.0.0.0:7447 or tls/0.0.0.0:7447 "
                        "(default: a loopback port, see --port); a non-loopback address "
                        "needs --secure")
    g.add_argument("--secure", action="store_true",
                   help="require credentials: generate one user per robot id (--robots plus "
                        "--spare-ids) and an access-control policy; files in OUT/security/")
    g.add_argument("--spare-ids", type=int, default=DEFAULT_SPARE_IDS, metavar="K",
                   help=f"with --secure, credentials for K more robot ids, for robots that "
                        f"attach later (default {DEFAULT_SPARE_IDS})")
    g.add_argument("--insecure", action="store_true",
                   help="allow --listen on a non-loopback address without --secure: anyone "
                        "who reaches the port can drive any robot")
    g.add_argument("--tls-cert", type=Path, default=None, metavar="PEM",
                   help="the world's TLS certificate, for a tls/ endpoint")
    g.add_argument("--tls-key", type=Path, default=None, metavar="PEM",
                   help="the private key of --tls-cert")
    g.add_argument("--tls-ca", type=Path, default=None, metavar="PEM",
                   help="the authority robots check --tls-cert against (default: the "
                        "certificate itself, when self-signed)")


def check_arguments(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """``p.error`` (exit 2) on a combination that makes no sense."""
    if args.listen is None and (args.tls_cert or args.tls_key or args.tls_ca):
        p.error("--tls-cert/--tls-key/--tls-ca need --listen tls/HOST:PORT")
    if args.inprocess and (args.listen or args.secure):
        p.error("--listen and --secure need the distributed mode, not --inprocess")
    if args.listen is not None and args.port:
        p.error("give the port in --listen, not with --port as well")
    if args.spare_ids < 0:
        p.error("--spare-ids must be at least 0")
    if args.listen is not None:
        try:
            proto, host, _ = parse_endpoint(args.listen)
        except ExposureError as exc:
            p.error(str(exc))
        if proto == "tls" and not args.secure:
            p.error("a tls/ endpoint needs --secure (TLS hides the traffic; the credentials "
                    "are what keep strangers out)")
        if proto == "tls" and not (args.tls_cert and args.tls_key):
            p.error(f"--listen {args.listen} needs --tls-cert and --tls-key")
        if proto != "tls" and (args.tls_cert or args.tls_key or args.tls_ca):
            p.error("--tls-cert/--tls-key/--tls-ca need a tls/ endpoint in --listen")
        if not is_loopback(host) and not args.secure and not args.insecure:
            p.error(f"--listen {args.listen} exposes the world beyond this host: add "
                    f"--secure (credentials and access control), or --insecure to accept "
                    f"that anyone who reaches the port can drive any robot")


def parse_endpoint(endpoint: str) -> tuple[str, str, int]:
    """``proto/host:port`` (IPv6 hosts in brackets) as (proto, host, port)."""
    proto, sep, address = endpoint.partition("/")
    host, colon, port = address.rpartition(":")
    if not sep or proto not in PROTOCOLS or not colon or not host or not port.isdigit() \
            or not 0 <= int(port) <= 65535:
        raise ExposureError(f"endpoint {endpoint!r} is not proto/host:port with proto one "
                            f"of {PROTOCOLS}")
    return proto, host.strip("[]"), int(port)


def _local_host(proto: str, host: str) -> str:
    """The address the launcher's own processes use to reach a world listening on ``host``."""
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        return host
    if not address.is_unspecified:
        return f"[{host}]" if address.version == 6 else host
    if proto == "tls":
        return "localhost"  # a certificate names hosts; localhost is the usual local one
    return "127.0.0.1" if address.version == 4 else "[::1]"


@dataclass
class Exposure:
    listen: str  # the world's endpoint
    connect: str  # what the launcher's processes connect to
    security: Provisioned | None = None
    insecure: bool = False  # --insecure: a non-loopback endpoint without credentials

    def world_args(self) -> list[str]:
        extra = ["--security", str(self.security.world)] if self.security else []
        if self.insecure:
            extra.append("--insecure")
        return ["--listen", self.listen, *extra]

    def store_args(self) -> list[str]:
        extra = ["--credentials", str(self.security.store)] if self.security else []
        return ["--connect", self.connect, *extra]

    def robot_args(self, rid: int) -> list[str]:
        if self.security is None:
            return ["--connect", self.connect, "--id", str(rid)]
        return ["--connect", self.connect, "--id", str(rid),  # the id shows in ps
                "--credentials", str(self.security.robots[rid])]

    def session_settings(self) -> dict[str, Any] | None:
        """For the launcher's own session (the operator's credentials)."""
        return self.security.operator_credentials().zenoh_settings() if self.security else None

    def attach_hint(self, started: int) -> str:
        """How to attach one more robot, given that ids 0..started-1 are taken."""
        proto, host, port = parse_endpoint(self.listen)
        if not is_loopback(host):  # for robots on other hosts: this host's name
            try:
                unspecified = ipaddress.ip_address(host).is_unspecified
            except ValueError:
                unspecified = False
            where = f"{proto}/{socket.gethostname() if unspecified else host}:{port}"
        else:
            where = self.connect
        if self.security is None:
            return f"python -m antnav.robot --connect {where}"
        spare = sorted(rid for rid in self.security.robots if rid >= started)
        if not spare:
            return "no spare ids (--spare-ids 0)"
        return (f"python -m antnav.robot --connect {where} --credentials "
                f"{self.security.folder}/robot-<id>.json, <id> in {spare[0]}..{spare[-1]}")


def check_port_free(host: str, port: int) -> None:
    """ExposureError when ``host:port`` cannot be listened on, before any process starts:
    a second run on a busy port would otherwise join its robots to the first run's world."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        # As zenoh binds: a port whose old connections linger in TIME_WAIT is free.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise ExposureError(f"port {port} on {host} is in use (another run?): pick "
                                    f"another port, or leave --port out for a free one") from None
            raise ExposureError(f"cannot listen on {host}:{port}: {exc.strerror}") from None


class ExposureOptions(Protocol):
    """What :func:`plan` reads of a run's options (launcher.options.LaunchOptions, which
    imports this module, hence a protocol)."""

    @property
    def listen(self) -> str | None: ...
    @property
    def port(self) -> int: ...
    @property
    def secure(self) -> bool: ...
    @property
    def spare_ids(self) -> int: ...
    @property
    def insecure(self) -> bool: ...
    @property
    def tls_cert(self) -> Path | None: ...
    @property
    def tls_key(self) -> Path | None: ...
    @property
    def tls_ca(self) -> Path | None: ...


def plan(args: ExposureOptions, robots: int, keys: Keys, out: Path) -> Exposure:
    """The endpoints (and, with --secure, the credentials) of one distributed run."""
    if args.listen is None:
        proto, host, port = "tcp", "127.0.0.1", args.port
    else:
        proto, host, port = parse_endpoint(args.listen)
    port = port or free_port()
    bracket = f"[{host}]" if ":" in host else host
    exposure = Exposure(listen=f"{proto}/{bracket}:{port}",
                        connect=f"{proto}/{_local_host(proto, host)}:{port}",
                        insecure=args.insecure)
    if args.secure:
        tls = None
        if proto == "tls":
            cert, key = args.tls_cert, args.tls_key
            if cert is None or key is None:  # check_arguments says so to a command line
                raise ExposureError(f"{proto}/{bracket}:{port} needs a certificate and its key")
            tls = TlsFiles(cert.resolve(), key.resolve(),
                           args.tls_ca.resolve() if args.tls_ca else None)
        try:
            exposure.security = provision(out / "security", keys,
                                          list(range(robots + args.spare_ids)), tls=tls)
        except SecurityError as exc:
            raise ExposureError(str(exc)) from exc
    return exposure
