"""Runs that go wrong on purpose: peers that misbehave (:mod:`.peers`), listeners that
watch (:mod:`.listeners`) and the lockstep runs that measure what they do to a swarm
(:mod:`.peer_runs`). tools/chaos.py and tools/listener_probe.py drive them from the command
line; the reliability tests (tests/test_peers.py) call them directly."""
