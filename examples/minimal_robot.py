#!/usr/bin/env python3
"""A robot written from docs/PROTOCOL.md alone: it imports only zenoh and msgpack.

It does not learn; it steers towards the brightest light sensor and away from the nearest
obstacle, which is enough to show that a robot in any language can join an antnav world:

    python launch.py --robots 0 --port 7447
    python examples/minimal_robot.py tcp/127.0.0.1:7447

Against a world started with --secure, give it a robot's credentials file (docs/SECURITY.md):

    python examples/minimal_robot.py tcp/HOST:7447 runs/.../security/robot-0.json
"""

import base64
import json
import queue
import sys
import time

import msgpack
import zenoh

ROOT = "antnav/v1"
# Directions of the 8 light sensors, degrees, + to the left (WorldInfo.body.light_directions).
FRONT_LEFT, FRONT_RIGHT = (0, 1, 2), (3, 4, 5)


def ask(session, key, payload=b""):
    """One reply's map, asking again until something answers."""
    while True:
        for reply in session.get(key, payload=payload, timeout=1.0):
            if reply.ok is not None:
                return msgpack.unpackb(reply.ok.payload.to_bytes())
        time.sleep(0.2)


def decide(sense, directions):
    ir, light = sense["ir"], sense["light"]
    left, right = sum(ir[i] for i in FRONT_LEFT), sum(ir[i] for i in FRONT_RIGHT)
    if max(ir[:6]) > 300:                 # an obstacle close: turn away from it, slow down
        return (15.0 if left > right else -15.0), -1
    brightest = max(range(8), key=lambda i: light[i])
    turn = max(-15.0, min(15.0, -directions[brightest]))  # + is clockwise, directions + left
    return turn, 1


def connect(endpoint, creds=None, patience_s=30.0):
    """A client session to the world, retrying while the world is still starting."""
    deadline = time.monotonic() + patience_s
    while True:
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps("client"))
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        if creds:  # a secured world: our user and password, and whom to trust for TLS
            conf.insert_json5("transport/auth/usrpwd/user", json.dumps(creds["user"]))
            conf.insert_json5("transport/auth/usrpwd/password", json.dumps(creds["password"]))
            if creds.get("tls_root_ca_pem"):
                ca = base64.b64encode(creds["tls_root_ca_pem"].encode()).decode()
                conf.insert_json5("transport/link/tls/root_ca_certificate_base64",
                                  json.dumps(ca))
        try:
            return zenoh.open(conf)
        except zenoh.ZError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def main(endpoint, credentials_file=None):
    inbox = queue.SimpleQueue()
    creds = json.load(open(credentials_file)) if credentials_file else None
    with connect(endpoint, creds) as s:
        # Credentials are for one robot id; without them the world hands out a free one.
        me = creds["robot"] if creds else ask(s, f"{ROOT}/world/join")["robot"]
        info = ask(s, f"{ROOT}/world/info")
        directions = info["body"]["light_directions"]
        s.declare_subscriber(f"{ROOT}/robot/{me}/sense",
                             lambda sample: inbox.put(("sense", sample.payload.to_bytes())))
        s.declare_subscriber(f"{ROOT}/world/status",
                             lambda sample: inbox.put(("status", sample.payload.to_bytes())))
        # BLOCK: a dropped act would leave the world waiting for it (docs/PROTOCOL.md).
        act = s.declare_publisher(f"{ROOT}/robot/{me}/act", express=True,
                                  congestion_control=zenoh.CongestionControl.BLOCK)
        token = s.liveliness().declare_token(f"{ROOT}/alive/robot/{me}")
        print(f"minimal robot {me} attached", file=sys.stderr)
        while True:
            kind, payload = inbox.get()
            message = msgpack.unpackb(payload)
            if kind == "status":
                if message.get("state") == "finished":
                    break
                continue
            if info["pheromone"]:  # the pheromone sensor: read it, even if we ignore it
                ask(s, f"{ROOT}/robot/{me}/read",
                    msgpack.packb({"v": 1, "tick": message["tick"], "robot": me,
                                   "x": message["x"], "y": message["y"]}))
            turn, speed_step = decide(message, directions)
            act.put(msgpack.packb({"v": 1, "tick": message["tick"], "robot": me, "turn": turn,
                                   "speed_step": speed_step, "retrace": 0, "events": []}))
        token.undeclare()


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447",
         sys.argv[2] if len(sys.argv) > 2 else None)
