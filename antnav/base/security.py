"""Credentials and Zenoh access control for a world that robots on other hosts reach.

``launch.py --secure`` provisions, per run: one user and password per robot id of a fixed
pool (Zenoh has no per-user templating, so every id gets its own rules, fixed at start), a
user for the pheromone store and one for the operator (the launcher's progress watcher and
viewers), the world's user dictionary, and an ``access_control`` configuration that denies
everything not granted below. The world is the Zenoh router every link ends at, so it is
where the rules are enforced; its own session is not subject to them.

A robot may publish only its own ``act``, ask only for its own ``deposit`` (besides
``world/info`` and ``pheromone/read``), declare only its own presence token, and receive
only its own ``sense``, ``world/status``, the world's presence and the replies to its own
queries. See docs/SECURITY.md.
"""

from __future__ import annotations

import base64
import json
import logging
import os
import secrets
import stat
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .protocol import Keys

log = logging.getLogger(__name__)

ROBOT, STORE, OPERATOR = "robot", "store", "operator"
ROLES = (ROBOT, STORE, OPERATOR)
USRPWD = "transport/auth/usrpwd"
TLS = "transport/link/tls"


class SecurityError(ValueError):
    """A credentials or security file that cannot be used; the message names it and says why."""


def robot_user(robot: int) -> str:
    return f"robot-{robot}"


@dataclass(frozen=True)
class Credentials:
    """What one process needs to be let in: its user and password, what it is, and the
    certificate authority that vouches for the world's TLS certificate (when TLS is used)."""

    user: str
    password: str
    role: str
    robot: int | None = None
    namespace: str = ""
    tls_root_ca_pem: str | None = None

    def zenoh_settings(self) -> dict[str, Any]:
        """Config paths and values for :func:`antnav.base.transport.open_session`."""
        settings: dict[str, Any] = {f"{USRPWD}/user": self.user,
                                    f"{USRPWD}/password": self.password}
        if self.tls_root_ca_pem:
            settings[f"{TLS}/root_ca_certificate_base64"] = base64.b64encode(
                self.tls_root_ca_pem.encode()).decode()
        return settings


def write_private(path: Path, text: str) -> None:
    """Write ``text`` readable by this user only (0600), whatever the umask."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        os.fchmod(f.fileno(), 0o600)  # an existing file keeps its mode otherwise
        f.write(text)


def write_credentials(path: Path, creds: Credentials) -> None:
    write_private(path, json.dumps(asdict(creds), indent=2) + "\n")


def _read_json(path: Path, what: str) -> dict:
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise SecurityError(f"cannot read {what} {path}: {exc.strerror or exc}") from exc
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SecurityError(f"{what} {path} is not JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise SecurityError(f"{what} {path} must hold a JSON object")
    return data


def load_credentials(path: Path, role: str | None = None) -> Credentials:
    """Read a credentials file written by ``launch.py --secure``; ``role``, when given, is the
    role the caller plays (a store's credentials do not make a robot)."""
    data = _read_json(path, "credentials file")
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode)
        if mode & 0o077:
            log.warning("credentials file %s is readable by others (mode %o); chmod 600 it",
                        path, mode)
    except OSError:
        pass
    for name in ("user", "password", "role"):
        if not isinstance(data.get(name), str) or not data[name]:
            raise SecurityError(f"credentials file {path}: {name!r} must be a non-empty string")
    if data["role"] not in ROLES:
        raise SecurityError(f"credentials file {path}: role {data['role']!r} not one of {ROLES}")
    if role is not None and data["role"] != role:
        raise SecurityError(f"credentials file {path} is for a {data['role']}, not a {role}")
    robot = data.get("robot")
    if data["role"] == ROBOT and (isinstance(robot, bool) or not isinstance(robot, int)
                                  or robot < 0):
        raise SecurityError(f"credentials file {path}: 'robot' must be an id >= 0")
    namespace = data.get("namespace", "")
    ca = data.get("tls_root_ca_pem")
    if not isinstance(namespace, str) or not (ca is None or isinstance(ca, str)):
        raise SecurityError(f"credentials file {path}: 'namespace' and 'tls_root_ca_pem' "
                            f"must be strings")
    return Credentials(user=data["user"], password=data["password"], role=data["role"],
                       robot=robot if data["role"] == ROBOT else None, namespace=namespace,
                       tls_root_ca_pem=ca)


# -- access control -------------------------------------------------------------------


def _rule(rule_id: str, flow: str, messages: list[str], key_exprs: list[str]) -> dict:
    return {"id": rule_id, "permission": "allow", "flows": [flow], "messages": messages,
            "key_exprs": key_exprs}


def access_control(keys: Keys, robot_ids: list[int]) -> dict:
    """The world's ``access_control`` config: default deny, and only the rules below.

    Ingress rules say what a user may send into the world's router; egress rules what the
    router forwards to it. Rules on exact keys (not wildcards) are also the fast ones."""
    k, everything = keys, f"{keys.root}/**"
    rules = [
        # Every robot: watch the world's presence, hear the run's status, ask who the world
        # is. Reads go on each robot's own key; the shared pheromone/read older robots use is
        # denied, as the shared deposit key is: no rule tells robots apart on it.
        _rule("robots-in", "ingress", ["declare_subscriber"], [k.world_status]),
        _rule("robots-in-ask", "ingress", ["query"], [k.world_info]),
        _rule("robots-in-watch", "ingress",
              ["declare_liveliness_subscriber", "liveliness_query"], [k.world_alive]),
        _rule("robots-out", "egress", ["put"], [k.world_status]),
        _rule("robots-out-replies", "egress", ["reply"], [k.world_info]),
        _rule("robots-out-presence", "egress", ["liveliness_token"], [k.world_alive]),
        # A publisher or querier sends only where someone declared interest, so a robot must
        # hear of the world's subscriber and the queryables (declarations carry no data).
        _rule("robots-out-interest", "egress", ["declare_subscriber", "declare_queryable"],
              [k.act_all, k.deposit_all, k.read_all_robots, k.world_info]),
        # The store: serve the pheromone queries (every robot's read and deposit keys) and say
        # it is up; hear the world's tick, which nobody else may say.
        _rule("store-in", "ingress", ["declare_queryable", "reply"],
              [k.pheromone_read, k.read_all_robots, k.pheromone_read_all, k.deposit_all,
               k.pheromone_field]),
        _rule("store-in-presence", "ingress", ["liveliness_token"], [k.pheromone_alive]),
        _rule("store-out", "egress", ["query"],
              [k.pheromone_read, k.read_all_robots, k.pheromone_read_all, k.deposit_all,
               k.pheromone_field]),
        _rule("store-in-tick", "ingress", ["declare_subscriber"], [k.world_tick]),
        _rule("store-out-tick", "egress", ["put"], [k.world_tick]),
        # ... and relay the deposits it accepts to viewers. Its publisher sends only when it
        # hears of a matching subscriber, and a recorder subscribes to the whole root, so the
        # store hears of every subscriber declaration (names of keys, no data).
        _rule("store-in-relay", "ingress", ["put"], [k.pheromone_deposits]),
        _rule("store-out-interest", "egress", ["declare_subscriber"], [everything]),
        # The operator (launcher, viewers): see everything, and ask the world to stop.
        _rule("operator-in", "ingress",
              ["declare_subscriber", "query", "declare_liveliness_subscriber",
               "liveliness_query"], [everything]),
        _rule("operator-in-control", "ingress", ["put"], [k.world_control]),
        # A recorder says it is there, so a recording world waits for it before tick 0.
        _rule("operator-in-recorder", "ingress", ["liveliness_token"], [k.recorder_alive]),
        _rule("operator-out", "egress", ["put", "reply", "liveliness_token",
                                         "declare_subscriber", "declare_queryable"],
              [everything]),
    ]
    subjects = [{"id": STORE, "usernames": [STORE]},
                {"id": OPERATOR, "usernames": [OPERATOR]}]
    policies = [
        {"id": STORE, "subjects": [STORE], "rules": ["store-in", "store-in-presence",
                                                     "store-out", "store-in-relay",
                                                     "store-out-interest", "store-in-tick",
                                                     "store-out-tick"]},
        {"id": OPERATOR, "subjects": [OPERATOR],
         "rules": ["operator-in", "operator-in-control", "operator-in-recorder",
                   "operator-out"]},
    ]
    shared = ["robots-in", "robots-in-ask", "robots-in-watch", "robots-out",
              "robots-out-replies", "robots-out-presence", "robots-out-interest"]
    for rid in robot_ids:
        user = robot_user(rid)
        own = [
            _rule(f"{user}-in", "ingress", ["put"], [k.act(rid), k.leave(rid)]),
            _rule(f"{user}-in-subscribe", "ingress", ["declare_subscriber"],
                  [k.sense(rid), k.error(rid)]),
            _rule(f"{user}-in-ask", "ingress", ["query"], [k.deposit(rid), k.read(rid)]),
            _rule(f"{user}-in-presence", "ingress", ["liveliness_token"],
                  [k.robot_alive(rid)]),
            _rule(f"{user}-out", "egress", ["put"], [k.sense(rid), k.error(rid)]),
            _rule(f"{user}-out-replies", "egress", ["reply"], [k.deposit(rid), k.read(rid)]),
        ]
        rules += own
        subjects.append({"id": user, "usernames": [user]})
        policies.append({"id": user, "subjects": [user],
                         "rules": shared + [r["id"] for r in own]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


# -- provisioning -----------------------------------------------------------------------


@dataclass(frozen=True)
class TlsFiles:
    """The world's TLS certificate and key (PEM), and the authority clients trust it by
    (``root_ca``; a self-signed certificate is its own)."""

    certificate: Path
    private_key: Path
    root_ca: Path | None = None

    def check(self) -> None:
        for what, path in (("TLS certificate", self.certificate),
                           ("TLS private key", self.private_key),
                           ("TLS root CA", self.root_ca)):
            if path is not None and not Path(path).is_file():
                raise SecurityError(f"{what} {path} is not a readable file")

    def root_ca_pem(self) -> str:
        path = self.root_ca or self.certificate
        try:
            text = Path(path).read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise SecurityError(f"cannot read TLS root CA {path}: {exc}") from exc
        if "-----BEGIN CERTIFICATE-----" not in text:
            raise SecurityError(f"TLS root CA {path} holds no PEM certificate")
        return text


def router_settings(dictionary_file: Path, acl: dict, tls: TlsFiles | None) -> dict[str, Any]:
    """Config paths and values for the world's router session."""
    settings: dict[str, Any] = {f"{USRPWD}/dictionary_file": str(dictionary_file),
                                "access_control": acl}
    if tls is not None:
        settings[f"{TLS}/listen_certificate"] = str(Path(tls.certificate).resolve())
        settings[f"{TLS}/listen_private_key"] = str(Path(tls.private_key).resolve())
    return settings


@dataclass
class Provisioned:
    """The files of one secured run (all 0600, in a 0700 folder)."""

    folder: Path
    world: Path  # the router's settings: user dictionary, access control, TLS
    store: Path
    operator: Path
    robots: dict[int, Path] = field(default_factory=dict)

    def operator_credentials(self) -> Credentials:
        return load_credentials(self.operator, OPERATOR)


def provision(folder: Path, keys: Keys, robot_ids: list[int], namespace: str = "",
              tls: TlsFiles | None = None) -> Provisioned:
    """Fresh passwords for the store, the operator and every robot id in ``robot_ids``,
    written under ``folder`` with the world's settings (``world.json``)."""
    if tls is not None:
        tls.check()
    ca = tls.root_ca_pem() if tls is not None else None
    folder.mkdir(parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    for old in folder.glob("robot-*.json"):  # an earlier run's pool may have been larger
        old.unlink()
    lines = []

    def issue(name: str, role: str, robot: int | None = None) -> Path:
        password = secrets.token_urlsafe(24)  # no ':' in it, the dictionary's separator
        lines.append(f"{name}:{password}")
        path = folder / f"{name}.json"
        write_credentials(path, Credentials(user=name, password=password, role=role,
                                            robot=robot, namespace=namespace,
                                            tls_root_ca_pem=ca))
        return path

    store, operator = issue(STORE, STORE), issue(OPERATOR, OPERATOR)
    robots = {rid: issue(robot_user(rid), ROBOT, rid) for rid in robot_ids}
    dictionary = folder / "users.txt"
    write_private(dictionary, "\n".join(lines) + "\n")
    world = folder / "world.json"
    write_private(world, json.dumps(router_settings(dictionary.resolve(),
                                                    access_control(keys, robot_ids), tls),
                                    indent=1) + "\n")
    return Provisioned(folder=folder, world=world, store=store, operator=operator,
                       robots=robots)


def load_router_settings(path: Path) -> dict[str, Any]:
    """The world's settings file (``world.json``), checked just enough to fail clearly."""
    data = _read_json(path, "security settings file")
    if not isinstance(data.get("access_control"), dict) or \
            not isinstance(data.get(f"{USRPWD}/dictionary_file"), str):
        raise SecurityError(f"security settings file {path} lacks 'access_control' or the "
                            f"user dictionary")
    if not Path(data[f"{USRPWD}/dictionary_file"]).is_file():
        raise SecurityError(f"security settings file {path}: user dictionary "
                            f"{data[f'{USRPWD}/dictionary_file']} is missing")
    return data
