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


def test_zenoh_ids_have_no_leading_zero_which_zenoh_refuses():
    """One uuid in 16 starts with 0: as a recorder's id the world's config refused it
    ("Leading 0s are not valid") and the recorded run failed."""
    import json

    import pytest
    import zenoh

    from antnav.transport import check_zid, listener_qos, new_zid

    zids = [new_zid() for _ in range(400)]
    assert all(check_zid(z) == z and not z.startswith("0") for z in zids)
    zenoh.Config().insert_json5("qos/network", json.dumps(listener_qos(zids[:50])))
    for bad in ("0abc", "0", "ABC", "g1", "1" * 33, ""):
        with pytest.raises(ValueError):
            check_zid(bad)
