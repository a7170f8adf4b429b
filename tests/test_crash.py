"""Crash-safe streamed output.

- SIGKILL at random moments (fixed seeds for the delays): every chunk the manifest names reads
  back with pyarrow and matches its checksum, the whole dataset directory reads, and every
  frame in it equals the same frame of an uninterrupted run; metrics.json is absent or valid.
- SIGINT (and SIGTERM) commit the current chunk, write metrics for what ran, exit 130 (143).
- A full disk, simulated in the writer and (where user namespaces allow it) real on a tiny
  tmpfs, is reported as "disk full …" with a non-zero status and the committed data intact.

The child runs are gated (:class:`helpers.GatedRun`): each waits after every commit until the
test lets it go on, so a kill lands mid-run on a fast machine as on a slow one.
``SWARMFIELD_KILLS=50 pytest tests/test_crash.py -s`` runs a longer kill battery and prints
what each kill left.
"""

from __future__ import annotations

import errno
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import pytest
from helpers import GatedRun, ReferenceRun, bits
from typer.testing import CliRunner

from swarmfield.cli import app
from swarmfield.record import atomic
from swarmfield.record.atomic import DiskFullError
from swarmfield.record.recorder import (
    FORMAT,
    content_hash,
    read_committed,
    read_manifest,
    verify,
)
from swarmfield.run import run

KILLS = int(os.environ.get("SWARMFIELD_KILLS", "5"))
SCENARIO = """\
name = "crash"
duration = 1.0
dt = 0.01
record_every = 0.01
seed = 7
[swarm]
count = 6
vehicle = "point"
[record]
chunk_frames = 5
"""


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> ReferenceRun:
    """An uninterrupted run of SCENARIO, in this process."""
    return ReferenceRun(tmp_path_factory.mktemp("crash"), SCENARIO, "crash.toml")


def assert_frames_match(table: pa.Table, ref: ReferenceRun) -> int:
    """Every row of ``table`` equals the reference row of the same (t, robot), bitwise; the
    frames are a prefix of the reference's (none missing in between, none doubled)."""
    table = table.sort_by([("t", "ascending"), ("robot", "ascending")])
    t = table.column("t").to_numpy()
    times = np.unique(t)
    assert np.array_equal(times, ref.times[: times.size]), "frames missing or not the run's"
    sub = ref.table.filter(pa.array(np.isin(ref.table.column("t").to_numpy(), times)))
    assert table.num_rows == sub.num_rows, "a frame is partial or doubled"
    assert table.schema.names == sub.schema.names
    for name in table.schema.names:
        assert np.array_equal(bits(table.column(name)), bits(sub.column(name))), name
    return int(times.size)


def check_run_dir(out: Path, ref: ReferenceRun) -> dict:
    """The invariants after a crash; returns what the crash left."""
    m = read_manifest(out)  # valid JSON (it is written atomically) …
    assert m is not None and m["format"] == FORMAT == "swarmfield-run/2"
    assert verify(out) == []  # … naming only complete chunks that match their checksums
    for entries in m["datasets"].values():
        for e in entries:
            assert pq.read_table(out / e["file"]).num_rows == e["rows"]
    committed = assert_frames_match(read_committed(out), ref)
    assert committed == m["frames"]
    on_disk = ds.dataset(out / "trajectory").to_table()  # no columns: no chunk written yet
    seen = assert_frames_match(on_disk, ref) if on_disk.num_columns else 0
    assert committed <= seen <= committed + 5  # at most one complete chunk not yet named
    ds.dataset(out / "reference").to_table()
    ds.dataset(out / "groups").to_table()
    metrics = out / "metrics.json"
    if metrics.exists():
        assert isinstance(json.loads(metrics.read_text()), dict)
    named = {e["file"] for entries in m["datasets"].values() for e in entries}
    named.add((m["checkpoint"] or {}).get("file"))
    stray = [
        p.name
        for sub in ("trajectory", "reference", "groups", "checkpoint")
        for p in (out / sub).glob("*")
        if f"{sub}/{p.name}" not in named
    ]
    return {"frames": committed, "unnamed": seen - committed, "stray": stray, "done": m["complete"]}


def start(ref: ReferenceRun, out: Path, *extra: str) -> GatedRun:
    """The CLI run of ``ref``'s scenario into ``out``, stopped after its first commit."""
    return GatedRun([str(ref.scenario), "--out", str(out), "--no-plots", *extra], out.parent)


def test_sigkill_at_random_moments_loses_no_committed_frame(tmp_path, reference):
    rng = random.Random(4)
    report = []
    for k in range(KILLS):
        out = tmp_path / f"kill-{k}"
        child = start(reference, out)
        # Let it commit a random number of frames, then let it compute and commit the next
        # chunk and kill it at a random moment of that (a chunk takes ~40 ms here, most of it
        # in fsync; on a faster machine the kill finds it waiting after the commit).
        child.advance_to(rng.randrange(0, reference.times.size - 20))
        child.go()
        time.sleep(rng.uniform(0.0, 0.05))
        child.proc.kill()
        rc, _ = child.finish(timeout=60)
        left = check_run_dir(out, reference)
        report.append((k, rc, left))
    print(f"\n{KILLS} SIGKILLs, frames committed of {reference.times.size}:")
    for k, rc, left in report:
        print(f"  kill {k}: rc {rc}, {left}")
    assert all(rc == -signal.SIGKILL for _, rc, _ in report)
    assert not any(left["done"] for _, _, left in report)  # every kill was mid-run


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_commits_the_chunk_writes_metrics_and_exits(tmp_path, reference, sig, status):
    out = tmp_path / "run"
    child = start(reference, out)
    child.advance_to(20)  # stopped after a commit: far from the end, whatever the speed
    child.proc.send_signal(sig)
    rc, stderr = child.finish(timeout=60)
    assert rc == status, stderr
    assert stderr.strip().splitlines() == [
        f"interrupted: the committed frames and their metrics are in {out}; "
        f"continue with `swarmfield run --resume {out}`"
    ]
    left = check_run_dir(out, reference)
    assert left["unnamed"] == 0 and left["stray"] == [] and not left["done"]
    m = read_manifest(out)
    # Nothing recorded was dropped: the checkpoint is the step after the last frame.
    assert m["checkpoint"]["step"] == m["last_step"] + 1
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["complete"] is False and metrics["status"] == "interrupted"
    assert 20 <= left["frames"] < reference.times.size


def test_a_second_signal_stops_at_once():
    from swarmfield.run import _Stop

    # what was there before: Python's handler, or SIG_IGN where the tests run in a job started
    # in the background by a non-interactive shell (it passes SIGINT ignored to its children)
    before = signal.getsignal(signal.SIGINT)
    with _Stop() as stop:
        os.kill(os.getpid(), signal.SIGINT)  # the first: a flag the loop polls
        time.sleep(0.01)
        assert stop.signum == signal.SIGINT
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)  # the second: out now
            time.sleep(0.01)
    assert signal.getsignal(signal.SIGINT) is before  # restored


# -- a full disk --------------------------------------------------------------------------------


def _fill_disk_after(monkeypatch, writes: int) -> None:
    real = atomic._write_bytes
    count = {"n": 0}

    def write(path, data):
        count["n"] += 1
        if count["n"] > writes:
            with open(path, "wb") as fh:  # a partial temporary file, as a real write leaves
                fh.write(data[: len(data) // 2])
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, data)

    monkeypatch.setattr(atomic, "_write_bytes", write)


def test_disk_full_is_reported_and_committed_data_is_intact(tmp_path, reference, monkeypatch):
    out = tmp_path / "run"
    # start (manifest, scenario) + 7 chunks (3 datasets, checkpoint, manifest) + one file
    _fill_disk_after(monkeypatch, writes=2 + 5 * 7 + 1)
    with pytest.raises(DiskFullError) as info:
        run(reference.scenario, out, plots=False)
    text = str(info.value)
    assert text.startswith(f"disk full while writing {out}/reference/part-000007.parquet; ")
    assert f"the 35 frames committed up to t = 0.34 s are intact in {out}" in text
    assert text.endswith(f"free space, then `swarmfield run --resume {out}`")
    left = check_run_dir(out, reference)
    assert left["frames"] == 35 and not (out / "metrics.json").exists()
    assert not [p for p in out.rglob(".*.tmp")]  # the partial file was removed
    monkeypatch.undo()  # space freed
    run(out=out, resume=True, plots=False)
    assert content_hash(out) == reference.hash


def test_cli_disk_full_exit_1_one_line(tmp_path, reference, monkeypatch):
    out = tmp_path / "run"
    _fill_disk_after(monkeypatch, writes=12)
    res = CliRunner().invoke(app, ["run", str(reference.scenario), "--out", str(out), "--no-plots"])
    assert res.exit_code == 1
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.output
    assert lines[0].startswith("error: disk full while writing ")
    assert "are intact in" in lines[0]
    check_run_dir(out, reference)


def _can_mount_tmpfs(probe: Path) -> bool:
    if shutil.which("unshare") is None or sys.platform != "linux":
        return False
    probe.mkdir()
    res = subprocess.run(
        ["unshare", "-rm", "sh", "-c", f"mount -t tmpfs -o size=64k tmpfs {probe}"],
        capture_output=True,
        timeout=30,
    )
    return res.returncode == 0


def test_real_disk_full_on_a_tiny_tmpfs(tmp_path, reference):
    mnt = tmp_path / "mnt"
    if not _can_mount_tmpfs(mnt):
        pytest.skip("no user namespace to mount a private tmpfs in")
    copy = tmp_path / "copy"
    run_cmd = " ".join(
        [sys.executable, "-m", "swarmfield", "run", str(reference.scenario)]
        + ["--out", f"{mnt}/run", "--no-plots"]
    )
    script = (
        f"mount -t tmpfs -o size=96k tmpfs {mnt} && cd {mnt} && {run_cmd}; rc=$?; "
        f"cp -a {mnt}/run {copy}; exit $rc"
    )
    res = subprocess.run(
        ["unshare", "-rm", "sh", "-c", script], capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 1, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: disk full while writing "), res.stderr
    left = check_run_dir(copy, reference)
    assert 0 < left["frames"] < reference.times.size
    print(f"\nreal ENOSPC on a 96 KiB tmpfs: {left}")
    run(out=copy, resume=True, plots=False)
    assert content_hash(copy) == reference.hash
