"""Access control: loopback by default, credentials and per-robot rules with --secure, TLS."""

from __future__ import annotations

import datetime
import ipaddress
import json
import os
import socket
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgpack
import pytest
from swarm_helpers import (
    ROOT,
    Launch,
    children_of,
    kill_all,
    load_summary,
    start_module,
    wait_until,
)

from antnav.base.protocol import Act, Deposit, Keys, ProtocolError, Status, encode
from antnav.base.security import (
    ROBOT,
    SecurityError,
    access_control,
    load_credentials,
    provision,
    robot_user,
)
from antnav.base.settings.field_config import FieldConfig
from antnav.base.transport import free_port, open_session
from antnav.launcher.command_line import parse_args
from antnav.launcher.exposure import parse_endpoint, plan
from antnav.pheromone.field import PheromoneField
from antnav.pheromone.store import PheromoneStore
from antnav.world.results import comparable

KEYS = Keys()


# -- the rules and files, without processes ----------------------------------------------


def _granted(acl: dict, user: str) -> dict[tuple[str, str], set[str]]:
    """(flow, message) -> key expressions the user's policies allow."""
    (policy,) = [p for p in acl["policies"] if user in p["subjects"]]
    rules = {r["id"]: r for r in acl["rules"]}
    granted: dict[tuple[str, str], set[str]] = {}
    for rule_id in policy["rules"]:
        rule = rules[rule_id]
        assert rule["permission"] == "allow"
        for flow in rule["flows"]:
            for message in rule["messages"]:
                granted.setdefault((flow, message), set()).update(rule["key_exprs"])
    return granted


def test_a_robot_may_send_only_on_its_own_keys_and_everything_else_is_denied():
    acl = access_control(KEYS, [0, 1, 2])
    assert acl["enabled"] and acl["default_permission"] == "deny"
    g = _granted(acl, robot_user(1))
    assert g[("ingress", "put")] == {KEYS.act(1), KEYS.leave(1)}
    assert g[("ingress", "liveliness_token")] == {KEYS.robot_alive(1)}
    assert g[("ingress", "query")] == {KEYS.deposit(1), KEYS.read(1), KEYS.world_info}
    assert g[("ingress", "declare_subscriber")] == {KEYS.sense(1), KEYS.error(1),
                                                    KEYS.world_status}
    assert g[("egress", "put")] == {KEYS.sense(1), KEYS.error(1), KEYS.world_status}
    assert g[("egress", "reply")] == {KEYS.deposit(1), KEYS.read(1), KEYS.world_info}
    # Nothing it may send names another robot; it may not join, control, or serve anything.
    sent = set().union(*(keys for (flow, _), keys in g.items() if flow == "ingress"))
    assert not [k for k in sent if "/robot/0/" in k or "/robot/2/" in k or k.endswith("/0")]
    assert KEYS.world_join not in sent and KEYS.world_control not in sent
    # Nor may it say which tick the world plays, or ask the world's batched read.
    assert KEYS.world_tick not in sent and KEYS.pheromone_read_all not in sent
    assert ("ingress", "declare_queryable") not in g and ("ingress", "delete") not in g
    # Store and operator have their own users, robots' keys are not theirs to send on.
    store = _granted(acl, "store")
    assert store[("ingress", "put")] == {KEYS.pheromone_deposits}  # its relay for viewers
    assert store[("ingress", "liveliness_token")] == {KEYS.pheromone_alive}
    operator = _granted(acl, "operator")
    assert operator[("ingress", "put")] == {KEYS.world_control}
    assert operator[("ingress", "liveliness_token")] == {KEYS.recorder_alive}


def test_provisioned_credentials_are_private_and_say_whose_they_are(tmp_path):
    p = provision(tmp_path / "security", Keys("run-a"), [0, 1], namespace="run-a")
    assert stat.S_IMODE(os.stat(p.folder).st_mode) == 0o700
    for path in [p.world, p.store, p.operator, *p.robots.values(), p.folder / "users.txt"]:
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o600, path
    creds = load_credentials(p.robots[1], ROBOT)
    assert (creds.user, creds.robot, creds.namespace) == ("robot-1", 1, "run-a")
    users = (p.folder / "users.txt").read_text().split()
    assert len(users) == 4 and f"robot-1:{creds.password}" in users
    assert len({u.split(":")[1] for u in users}) == 4  # every user its own password
    with pytest.raises(SecurityError, match="for a store, not a robot"):
        load_credentials(p.store, ROBOT)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SecurityError, match="bad.json is not JSON"):
        load_credentials(bad)
    with pytest.raises(SecurityError, match="cannot read"):
        load_credentials(tmp_path / "missing.json")


@pytest.mark.parametrize("argv,needle", [
    (["--listen", "tcp/0.0.0.0:7447"], "--secure"),
    (["--listen", "tcp/192.0.2.1:7447"], "--secure"),
    (["--listen", "tls/0.0.0.0:7447", "--insecure"], "needs --secure"),
    (["--listen", "tls/0.0.0.0:7447", "--secure"], "--tls-cert and --tls-key"),
    (["--listen", "tcp/127.0.0.1:7447", "--port", "7447"], "not with --port"),
    (["--listen", "udp/127.0.0.1:7447"], "proto/host:port"),
    (["--secure", "--inprocess"], "distributed"),
])
def test_exposing_the_world_without_credentials_is_refused(argv, needle, capsys):
    with pytest.raises(SystemExit) as exc:
        parse_args(argv)
    assert exc.value.code == 2
    assert needle in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["--listen", "tcp/127.0.0.1:7447"],
                                  ["--listen", "tcp/0.0.0.0:7447", "--secure"],
                                  ["--listen", "tcp/0.0.0.0:7447", "--insecure"]])
def test_loopback_secured_or_explicitly_insecure_listening_is_accepted(argv):
    parse_args(argv)


def test_wrong_security_files_stop_a_process_with_a_clear_error(tmp_path, capsys):
    import antnav.robot.__main__ as robot_main
    import antnav.world.__main__ as world_main

    p = provision(tmp_path / "security", KEYS, [0])
    assert robot_main.main(["--connect", "tcp/127.0.0.1:9", "--credentials", str(p.store)]) == 2
    assert "is for a store, not a robot" in capsys.readouterr().err
    assert robot_main.main(["--connect", "tcp/127.0.0.1:9", "--id", "3",
                            "--credentials", str(p.robots[0])]) == 2
    assert "robot 0's" in capsys.readouterr().err
    (p.folder / "users.txt").unlink()
    assert world_main.main(["--security", str(p.world)]) == 2
    assert "user dictionary" in capsys.readouterr().err


def test_endpoints_local_processes_reach_and_the_hint_for_other_hosts(tmp_path):
    def planned(listen: str, secure: bool = False):
        args = parse_args(["--listen", listen, "--spare-ids", "2"]
                          + (["--secure"] if secure else ["--insecure"]))
        return plan(args, 1, KEYS, tmp_path)

    e = planned("tcp/0.0.0.0:7000", secure=True)
    assert (e.listen, e.connect) == ("tcp/0.0.0.0:7000", "tcp/127.0.0.1:7000")
    assert e.robot_args(2)[-1] == str(tmp_path / "security" / "robot-2.json")
    assert f"tcp/{socket.gethostname()}:7000" in e.attach_hint(1) and "1..2" in e.attach_hint(1)
    assert planned("tcp/[::]:7001").connect == "tcp/[::1]:7001"
    assert planned("tcp/192.0.2.7:7002").connect == "tcp/192.0.2.7:7002"
    assert planned("tcp/127.0.0.1:0").listen != "tcp/127.0.0.1:0"  # a free port, known
    assert parse_endpoint("tls/[::1]:7447") == ("tls", "::1", 7447)


def test_the_store_refuses_a_deposit_in_another_robots_name():
    store = PheromoneStore(PheromoneField(100.0, 100.0, FieldConfig()), KEYS)
    batch = encode(Deposit(tick=0, robot=1, seq=0, kind="attractive", points=[(5.0, 5.0)]))
    with pytest.raises(ProtocolError, match="deposit for robot 1 asked on"):
        store.handle_robot_deposit(KEYS.deposit(0), batch)
    store.handle_robot_deposit(KEYS.deposit(1), batch)
    assert store.deposits == 1


# -- real processes ----------------------------------------------------------------------


def _socket_inodes(pid: int) -> set[str]:
    inodes = set()
    try:
        for fd in Path(f"/proc/{pid}/fd").iterdir():
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    except OSError:
        pass
    return inodes


def _bound_sockets(inodes: set[str]) -> list[tuple[str, str, str]]:
    """(table, local address, state) of the listening TCP and bound UDP sockets in ``inodes``."""
    found = []
    for table in ("tcp", "tcp6", "udp", "udp6"):
        for line in Path(f"/proc/net/{table}").read_text().splitlines()[1:]:
            fields = line.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if inode in inodes and (state == "0A" or table.startswith("udp")):
                found.append((table, local, state))
    return found


def _address(table: str, local: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address:
    raw = bytes.fromhex(local.split(":")[0])
    if table.endswith("6"):  # four host-order 32-bit words
        raw = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
        return ipaddress.IPv6Address(raw)
    return ipaddress.IPv4Address(raw[::-1])


def test_by_default_every_process_listens_on_loopback_only(tmp_path):
    launch = Launch("--robots", "2", "--ticks", "1000000", "--out", str(tmp_path))
    try:
        def tree() -> list[int]:
            kids = launch.children()
            return [launch.proc.pid, *kids, *(g for k in kids for g in children_of(k))]

        def sockets() -> list:
            return _bound_sockets(set().union(*(_socket_inodes(p) for p in tree())))

        assert wait_until(lambda: len(launch.children()) == 4 and any(
            s[2] == "0A" for s in sockets()), 30)
        # Every process has opened its session once the run is under way: the world writes
        # its tick-0 checkpoint when every robot and the store have joined (a fixed wait was
        # not enough on a loaded machine, and then saw fewer sockets than there are).
        assert wait_until(lambda: (tmp_path / "summary.json").exists(), 60)
        found = sockets()
    finally:
        launch.close()
    assert [s for s in found if s[2] == "0A"], "the world listens somewhere"
    exposed = [s for s in found if not _address(s[0], s[1]).is_loopback]
    assert not exposed, f"sockets bound beyond loopback: {exposed}"


def _start_secure(tmp_path: Path, *extra: str) -> tuple[Launch, int, Path]:
    port = free_port()
    launch = Launch("--scenario", "fig6b", "--secure", "--port", str(port),
                    "--out", str(tmp_path), *extra)
    security = tmp_path / "security"
    assert wait_until(lambda: (security / "world.json").exists() and _listening(port), 30)
    return launch, port, security


def _listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def _status_watch(session, keys: Keys = KEYS) -> tuple[list[Status], object]:
    seen: list[Status] = []
    sub = session.declare_subscriber(keys.world_status,
                                     lambda s: seen.append(Status.from_wire(
                                         s.payload.to_bytes())))
    return seen, sub


def test_wrong_or_no_credentials_are_refused_and_valid_ones_join(tmp_path):
    launch, port, security = _start_secure(tmp_path, "--robots", "1", "--spare-ids", "1",
                                           "--ticks", "1000000")
    endpoint = f"tcp/127.0.0.1:{port}"
    wrong = tmp_path / "wrong.json"
    creds = json.loads((security / "robot-1.json").read_text())
    wrong.write_text(json.dumps({**creds, "password": "guessed"}))
    robots = []
    try:
        attempts = {
            "wrong password": ["--credentials", str(wrong)],
            "no credentials": ["--id", "1"],
        }
        for args in attempts.values():
            robots.append(start_module("antnav.robot", "--connect", endpoint, "--start-timeout",
                                       "3", "--no-checkpoint", *args, stderr=subprocess.PIPE,
                                       text=True))
        for (name, _), robot, needle in zip(attempts.items(), robots,
                                            ("with the credentials in", "needs --credentials")):
            _, err = robot.communicate(timeout=30)
            assert robot.returncode == 1, name
            assert "did not let this process in" in err and needle in err, (name, err)
            assert "Traceback" not in err and ".rs:" not in err, (name, err)
        operator = load_credentials(security / "operator.json")
        with open_session("client", connect=[endpoint],
                          settings=operator.zenoh_settings()) as session:
            seen, sub = _status_watch(session)
            assert wait_until(lambda: seen and seen[-1].state == "running", 30)
            assert all(1 not in s.robots for s in seen)  # nobody got in as robot 1
            robots.append(start_module("antnav.robot", "--connect", endpoint, "--no-checkpoint",
                                       "--credentials", str(security / "robot-1.json")))
            assert wait_until(lambda: 1 in seen[-1].robots, 30), "the real robot 1 joins"
            sub.undeclare()
    finally:
        kill_all(robots)
        launch.close()


class Attacker(threading.Thread):
    """Robot 0's owner, in a session of its own, tries to drive robot 1, to pass as robot 2
    (an id of the spare pool nobody runs), to read robot 1's senses and to deposit as it."""

    def __init__(self, endpoint: str, settings: dict | None, launch: Launch) -> None:
        super().__init__(daemon=True)
        self.endpoint, self.settings, self.launch = endpoint, settings, launch
        self.acts = self.senses = 0
        self.deposit_replies: list[str] = []

    def run(self) -> None:
        with open_session("client", connect=[self.endpoint], settings=self.settings) as s:
            seen, _ = _status_watch(s)
            s.declare_subscriber(KEYS.sense(1), lambda _: setattr(self, "senses",
                                                                  self.senses + 1))
            token = s.liveliness().declare_token(KEYS.robot_alive(2))
            forged = False
            running_at = None  # robot 2 is held up until a second after the world ticks
            while self.launch.proc.poll() is None:
                if running_at is None and seen and seen[-1].state == "running":
                    running_at = time.monotonic()
                if token is not None and running_at and time.monotonic() - running_at > 1.0:
                    token.undeclare()  # a world that took it waits for robot 2 meanwhile
                    token = None
                tick = seen[-1].tick if seen else 0
                for t in range(tick, tick + 60):  # commands for the ticks about to come
                    for body in (1, 0):  # in robot 1's name, and openly in robot 0's
                        s.put(KEYS.act(1), encode(Act(tick=t, robot=body, turn=15.0,
                                                      speed_step=1, retrace=0, events=[])))
                        self.acts += 1
                if not forged and seen and seen[-1].state == "running":  # the store is up
                    forged = True
                    self.forge_deposits(s, tick)
                time.sleep(0.05)


    def forge_deposits(self, s, tick: int) -> None:
        """A deposit in robot 1's name, on robot 1's key and on our own."""
        batch = encode(Deposit(tick=tick, robot=1, seq=10**6, kind="repulsive",
                               points=[(300.0, 300.0)]))
        for key, attempts in ((KEYS.deposit(1), 1), (KEYS.deposit(0), 20)):
            for _ in range(attempts):  # a new session may not know the store's queryable yet
                replies = list(s.get(key, payload=batch, timeout=1.0))
                for reply in replies:
                    payload = (reply.ok or reply.err).payload.to_bytes()
                    self.deposit_replies.append(f"{key}: {msgpack.unpackb(payload)}")
                if replies:
                    break
                time.sleep(0.1)


def test_a_robot_cannot_drive_another_or_pass_for_it(tmp_path):
    common = ("--robots", "2", "--spare-ids", "1", "--ticks", "300", "--seed", "4")

    def run(name: str, secure: bool, attack: bool) -> Attacker | None:
        out = tmp_path / name
        if secure:
            launch, port, security = _start_secure(out, *common)
            settings = load_credentials(security / "robot-0.json").zenoh_settings()
        else:
            port = free_port()
            # The attacker leaves before the end: without a grace the lockstep world would
            # keep its seat and wait for it.
            launch = Launch("--scenario", "fig6b", "--port", str(port), "--out", str(out),
                            "--presence-grace", "1", *common)
            settings = None
            assert wait_until(lambda: _listening(port), 30)
        attacker = Attacker(f"tcp/127.0.0.1:{port}", settings, launch) if attack else None
        try:
            if attacker:
                attacker.start()
            code, _, err = launch.wait(timeout=90)
            if attacker:
                attacker.join(timeout=10)
        finally:
            launch.close()
        assert code == 0, err
        return attacker

    run("clean", secure=True, attack=False)
    attacker = run("attacked", secure=True, attack=True)
    assert attacker.acts > 100
    clean, attacked = load_summary(tmp_path / "clean"), load_summary(tmp_path / "attacked")
    assert attacked["rejections"] == {}  # the world never even saw the forged commands
    assert comparable(attacked) == comparable(clean)  # robot 1 moved exactly as unattacked
    assert [r["robot"] for r in attacked["per_robot"]] == [0, 1]  # no robot 2 ever
    assert attacker.senses == 0  # robot 1's senses are robot 1's
    # On robot 1's key the deposit never reached the store; on our own key the store saw a
    # deposit in robot 1's name, and refused it.
    assert len(attacker.deposit_replies) == 1, attacker.deposit_replies
    assert "deposit for robot 1 asked on" in attacker.deposit_replies[0]
    assert (tmp_path / "attacked" / "pheromone_field.json").read_text() == \
        (tmp_path / "clean" / "pheromone_field.json").read_text()

    # The same attack on a world without --secure works: the test would notice a hole.
    attacker = run("open", secure=False, attack=True)
    opened = load_summary(tmp_path / "open")
    assert opened["rejections"]["robot/act"] > 0
    assert 2 in [r["robot"] for r in opened["per_robot"]] and attacker.senses > 0


def _certificates(folder: Path) -> tuple[Path, Path, Path]:
    """A CA and a certificate it signs for localhost and 127.0.0.1, made here for the test."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    now = datetime.datetime.now(datetime.UTC)
    ca_key, key = ec.generate_private_key(ec.SECP256R1()), ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "antnav test CA")])
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name)
          .public_key(ca_key.public_key()).serial_number(x509.random_serial_number())
          .not_valid_before(now - datetime.timedelta(days=1))
          .not_valid_after(now + datetime.timedelta(days=1))
          .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True,
                                       crl_sign=True, content_commitment=False,
                                       key_encipherment=False, data_encipherment=False,
                                       key_agreement=False, encipher_only=False,
                                       decipher_only=False), critical=True)
          .sign(ca_key, hashes.SHA256()))
    cert = (x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "localhost")]))
            .issuer_name(ca_name).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(days=1))
            .not_valid_after(now + datetime.timedelta(days=1))
            .add_extension(x509.SubjectAlternativeName([
                x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]),
                critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .sign(ca_key, hashes.SHA256()))
    paths = folder / "ca.pem", folder / "world.pem", folder / "world-key.pem"
    paths[0].write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    paths[1].write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    paths[2].write_bytes(key.private_bytes(serialization.Encoding.PEM,
                                           serialization.PrivateFormat.PKCS8,
                                           serialization.NoEncryption()))
    return paths


def test_a_tls_run_completes_and_an_untrusting_robot_is_refused(tmp_path):
    ca, cert, key = _certificates(tmp_path)
    port = free_port()
    out = tmp_path / "run"
    launch = Launch("--robots", "2", "--spare-ids", "1", "--ticks", "300", "--scenario", "fig6b",
                    "--secure", "--listen", f"tls/localhost:{port}", "--tls-cert", str(cert),
                    "--tls-key", str(key), "--tls-ca", str(ca), "--out", str(out))
    stranger = None
    try:
        creds_file = out / "security" / "robot-2.json"
        assert wait_until(lambda: creds_file.exists() and _listening(port), 30)
        creds = json.loads(creds_file.read_text())
        assert "BEGIN CERTIFICATE" in creds["tls_root_ca_pem"]
        # The right password but no trust in the world's certificate: no link.
        untrusting = tmp_path / "untrusting.json"
        untrusting.write_text(json.dumps({**creds, "tls_root_ca_pem": None}))
        stranger = start_module("antnav.robot", "--connect", f"tls/localhost:{port}",
                                "--credentials", str(untrusting), "--start-timeout", "3",
                                "--no-checkpoint", stderr=subprocess.PIPE, text=True)
        _, err = stranger.communicate(timeout=30)
        assert stranger.returncode == 1 and "did not let this process in" in err, err
        code, _, err = launch.wait(timeout=90)
    finally:
        kill_all([stranger])
        launch.close()
    assert code == 0, err
    summary = load_summary(out)
    assert summary["complete"] and summary["ticks"] == 300
    assert [r["robot"] for r in summary["per_robot"]] == [0, 1]


def test_the_minimal_robot_attaches_to_a_secured_world_with_its_credentials(tmp_path):
    launch, port, security = _start_secure(tmp_path, "--robots", "0", "--spare-ids", "1",
                                           "--ticks", "500")
    example = ROOT / "examples" / "minimal_robot.py"
    robot = None
    try:
        robot = subprocess.Popen([sys.executable, "-I", str(example), f"tcp/127.0.0.1:{port}",
                                  str(security / "robot-0.json")], cwd=tmp_path,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        code, _, err = launch.wait(timeout=60)
        assert robot.wait(timeout=15) == 0
    finally:
        kill_all([robot])
        launch.close()
    assert code == 0, err
    (only,) = load_summary(tmp_path)["per_robot"]
    assert only["robot"] == 0 and only["ticks"] == 500


def test_a_secured_run_records_as_much_as_an_open_one(tmp_path):
    """The viewer/recorder watches a --secure run as the operator; the access rules must let
    every channel through, the store's relay of accepted deposits included."""
    from collections import Counter

    from mcap.reader import make_reader

    def channels(path: Path) -> Counter:
        counts: Counter = Counter()
        with open(path, "rb") as f:
            for _schema, channel, _message in make_reader(f).iter_messages():
                counts[channel.topic.rsplit("/", 1)[-1]] += 1
        return counts

    common = ("--robots", "2", "--ticks", "300", "--seed", "2")
    for name, extra in (("open", ()), ("secure", ("--secure",))):
        launch = Launch(*common, *extra, "--record", str(tmp_path / f"{name}.mcap"),
                        "--out", str(tmp_path / name))
        code, _, err = launch.wait(timeout=90)
        launch.close()
        assert code == 0, err
    open_run, secure_run = channels(tmp_path / "open.mcap"), channels(tmp_path / "secure.mcap")
    for channel in ("sense", "act", "scene", "deposits"):
        assert secure_run[channel] == open_run[channel] > 0, channel
