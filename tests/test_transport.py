"""antnav.base.transport pieces that need no Zenoh session."""

import json
import os

import pytest
import zenoh

from antnav.base.transport import (
    ONE_THREAD_RUNTIME,
    RUNTIME_ENV,
    check_zid,
    new_zid,
    use_one_zenoh_thread,
)


def test_one_zenoh_thread_is_the_default_and_an_explicit_runtime_wins(monkeypatch):
    monkeypatch.delenv(RUNTIME_ENV, raising=False)
    use_one_zenoh_thread()
    assert os.environ[RUNTIME_ENV] == ONE_THREAD_RUNTIME
    monkeypatch.setenv(RUNTIME_ENV, "(app: (worker_threads: 2))")
    use_one_zenoh_thread()
    assert os.environ[RUNTIME_ENV] == "(app: (worker_threads: 2))"


def test_a_new_zenoh_id_is_one_zenoh_accepts_every_time():
    """uuid4().hex starts with 0 one time in 16, and zenoh refuses leading zeros: a
    recorded run then failed at start, now and then."""
    ids = [new_zid() for _ in range(200)]
    assert len(set(ids)) == 200
    for zid in ids:
        assert len(zid) == 32 and zid[0] != "0" and check_zid(zid) == zid
    for zid in ids[:20]:
        zenoh.Config().insert_json5("id", json.dumps(zid))  # raises on an id zenoh refuses


@pytest.mark.parametrize("bad", ["0abc", "0", "", "XYZ", "a" * 33])
def test_an_id_zenoh_would_refuse_is_refused_with_a_reason(bad):
    with pytest.raises(ValueError, match="is not a zenoh id"):
        check_zid(bad)
    if bad.startswith("0"):
        with pytest.raises(Exception, match="Leading 0s"):
            zenoh.Config().insert_json5("id", json.dumps(bad))
