"""The store on every backend (SQLite or PostgreSQL records, folder or S3 blobs: the
`backend` fixture, tests/service/conftest.py): atomic puts, content addressing, expiry,
restart, and kill -9 safety."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from service.storage import open_store
from service.storage.local import LocalStore, StoreLockedError

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def store(tmp_path, backend):
    s = open_store(tmp_path / "data", **backend)
    yield s
    s.close()


def blobs(store) -> list[str]:
    return [n for n in store.blobs.names() if not n.startswith("jobs/")]


def test_put_get_read_list_delete(store):
    a = store.put("motion", b"HIERARCHY a", {"name": "a"})
    b = store.put("motion", b"HIERARCHY b", {"name": "b"})
    assert store.get("motion", a.id) == a
    assert store.read(a) == b"HIERARCHY a"
    assert [r.id for r in store.list("motion")] == [b.id, a.id]  # newest first
    assert store.count("motion") == 2
    assert store.list("style_code") == []
    assert store.delete("motion", a.id) is True
    assert store.delete("motion", a.id) is False
    assert store.get("motion", a.id) is None
    assert store.count("motion") == 1


def test_each_upload_its_own_record_over_a_shared_blob(store):
    first = store.put("motion", b"same bytes", {"name": "first"})
    again = store.put("motion", b"same bytes", {"name": "second"}, owner="kB")
    assert again.id != first.id and again.meta == {"name": "second"} and again.owner == "kB"
    assert store.get("motion", first.id).meta == {"name": "first"}
    assert store.get("motion", again.id) is None  # another owner's
    # Putting an existing id answers the existing record.
    assert store.put("motion", b"other", {"name": "x"}, id=first.id) == first
    # Records over the same content share the blob; it goes with the last of them.
    other = store.put("result", b"same bytes", {}, id="job1")
    assert len(blobs(store)) == 1
    assert not store.delete("motion", first.id, owner="kB")  # not kB's to delete
    assert store.delete("motion", first.id)
    assert store.read(other) == b"same bytes"
    assert store.delete("result", "job1")
    assert store.read(store.get("motion", again.id, owner="kB")) == b"same bytes"
    assert store.delete("motion", again.id, owner="kB")
    assert blobs(store) == []


def test_expired_records_are_purged(store):
    old = store.put("result", b"old", {}, id="j-old", expires=time.time() - 1)
    new = store.put("result", b"new", {}, id="j-new", expires=time.time() + 3600)
    keep = store.put("motion", b"kept", {})
    assert store.purge_expired() == 1
    assert store.get("result", old.id) is None
    assert store.get("result", new.id) is not None and store.get("motion", keep.id) is not None


def test_unknown_kind_is_refused(store):
    with pytest.raises(ValueError):
        store.put("video", b"x", {})


def test_survives_reopen_and_locks_the_data_dir(tmp_path, backend):
    s = open_store(tmp_path / "d", **backend)
    rec = s.put("style_code", b"\x00\x01", {"source": "bvh"})
    with pytest.raises(StoreLockedError):
        open_store(tmp_path / "d", **backend)  # one process per data dir
    s.close()
    s = open_store(tmp_path / "d", **backend)
    assert s.get("style_code", rec.id) == rec and s.read(rec) == b"\x00\x01"
    s.close()


def test_reopen_sweeps_what_a_crash_leaves(tmp_path):
    s = LocalStore(tmp_path / "d")
    kept = s.put("motion", b"kept", {})
    s.close()
    # What a crash between the blob rename and the commit, or mid-write, leaves behind:
    orphan = tmp_path / "d" / "blobs" / "ab" / ("ab" + "0" * 62)
    orphan.parent.mkdir(exist_ok=True)
    orphan.write_bytes(b"orphan")
    (tmp_path / "d" / "tmp" / "half.part").write_bytes(b"half")
    s = LocalStore(tmp_path / "d")
    assert not orphan.exists() and list((tmp_path / "d" / "tmp").iterdir()) == []
    assert s.read(kept) == b"kept" and s.verify() == []
    s.close()


WRITER = textwrap.dedent("""
    import json, os, sys
    from service.storage import open_store
    store = open_store(sys.argv[1], **json.loads(sys.argv[2]))
    i = 0
    while True:
        # big enough that a kill lands mid-write some of the time
        data = os.urandom(64) + bytes(200_000 + i)
        rec = store.put("motion", data, {"i": i})
        print(rec.id, rec.digest, flush=True)  # acknowledged only once put() returned
        i += 1
""")


@pytest.mark.slow
def test_kill_minus_9_during_writes_loses_nothing_acknowledged(tmp_path, backend):
    data_dir = tmp_path / "d"
    acknowledged = []
    for round_ in range(3):
        proc = subprocess.Popen(
            [sys.executable, "-c", WRITER, str(data_dir), json.dumps(backend)],
            cwd=REPO,
            stdout=subprocess.PIPE,
            text=True,
        )
        deadline = time.time() + 30
        lines = []
        while len(lines) < 5 + 3 * round_ and time.time() < deadline:
            lines.append(proc.stdout.readline().split())
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        lines += [line.split() for line in proc.stdout.read().splitlines()]
        acknowledged += [tuple(x) for x in lines if len(x) == 2]
        assert len(acknowledged) >= 5
    store = LocalStore(data_dir, **backend)
    try:
        for record_id, digest in acknowledged:
            record = store.get("motion", record_id)
            assert record is not None and record.digest == digest
        assert store.verify() == []
        assert list((data_dir / "tmp").iterdir()) == []
        stored = {name.rpartition("/")[2] for name in blobs(store)}
        recorded = {r.digest for r in store.list("motion", limit=1000)}
        if store.blobs.private:  # swept at the start: exactly the records' blobs
            assert stored == recorded
        else:  # a shared store keeps a blob a crash left before its record: never fewer
            assert recorded <= stored
    finally:
        store.close()


@pytest.mark.parametrize("backend", ["postgres+folder"], indirect=True)
def test_a_blob_is_never_deleted_under_a_record_another_process_just_made(tmp_path, backend):
    """Store A deletes the last record of a blob while store B (another process, as far as
    locks go: its own data dir) puts the same bytes. B must not reuse the blob A is about
    to remove: the advisory lock on the digest makes B wait for A's delete to finish."""
    a = open_store(tmp_path / "a", **backend)
    b = open_store(tmp_path / "b", **backend)
    try:
        first = a.put("motion", b"shared bytes", {})
        real_delete = a.blobs.delete
        deleting = threading.Event()

        def slow_delete(name):  # widen the window between the commit and the unlink
            deleting.set()
            time.sleep(0.5)
            real_delete(name)

        a.blobs.delete = slow_delete
        worker = threading.Thread(target=a.delete, args=("motion", first.id))
        worker.start()
        assert deleting.wait(10)
        second = b.put("motion", b"shared bytes", {})
        worker.join()
        assert b.read(second) == b"shared bytes"
        assert b.verify() == []
    finally:
        a.close()
        b.close()
