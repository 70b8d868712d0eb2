"""antnav.transport pieces that need no Zenoh session."""

import os

from antnav.transport import ONE_THREAD_RUNTIME, RUNTIME_ENV, use_one_zenoh_thread


def test_one_zenoh_thread_is_the_default_and_an_explicit_runtime_wins(monkeypatch):
    monkeypatch.delenv(RUNTIME_ENV, raising=False)
    use_one_zenoh_thread()
    assert os.environ[RUNTIME_ENV] == ONE_THREAD_RUNTIME
    monkeypatch.setenv(RUNTIME_ENV, "(app: (worker_threads: 2))")
    use_one_zenoh_thread()
    assert os.environ[RUNTIME_ENV] == "(app: (worker_threads: 2))"
