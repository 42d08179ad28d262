"""manus.batch: Dask runs equal sequential runs, a dead worker's jobs are retried, an
interrupted batch resumes without redoing finished jobs, a failing job is reported. The Dask
tests skip with a message where dask.distributed is not installed."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import manus
from manus import batch


def jobs(n, motion="pinch"):
    # Seeded strengths of three finger muscles, as a sensitivity study would draw them.
    import random

    rng = random.Random(20261215)
    out = []
    for k in range(n):
        f = {m: round(rng.uniform(0.8, 1.2), 3) for m in ("FDS2", "FDP2", "EIP")}
        ops = ", ".join(f'Scale(muscle: "{m}", factor: {v})' for m, v in f.items())
        out.append({"name": f"job{k:03d}", "motion": motion, "operations": f"[{ops}]", "seed": k})
    return out


def files(folder):
    return {p.name: p.read_bytes() for p in sorted(Path(folder).glob("*.json"))}


def test_sequential_run_writes_one_file_per_job_and_reports_failures(tmp_path):
    study = jobs(3) + [{"name": "bad", "motion": "pinch", "operations": '[Scale(muscle: "FDX2", factor: 1.1)]'}]
    table = batch.run(study, tmp_path, client="sequential", progress=False)
    assert list(table.index) == ["job000", "job001", "job002", "bad"]
    assert list(table["status"]) == ["ok", "ok", "ok", "failed"]
    assert "FDX2" in table.loc["bad", "error"]
    assert set(files(tmp_path)) == {"job000.json", "job001.json", "job002.json"}
    record = batch.load(tmp_path, "job001")
    assert record["activations"].shape == (201, 38)
    assert record["summary"]["seed"] == 1
    # The summary table's per-muscle columns are the record's.
    assert table.loc["job001", "peak_activation.EIP"] == record["summary"]["peak_activation"]["EIP"]
    # Again: everything finished is read back, the failed job is tried again.
    again = batch.run(study, tmp_path, client="sequential", progress=False)
    assert list(again["status"]) == ["resumed", "resumed", "resumed", "failed"]
    with pytest.raises(ValueError, match="used twice"):
        batch.run(jobs(2) + jobs(1), tmp_path, client="sequential")


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def test_a_two_worker_cluster_equals_the_sequential_run(cluster, tmp_path):
    study = jobs(8)
    table = batch.run(study, tmp_path / "dask", client=cluster, progress=False)
    assert set(table["status"]) == {"ok"}
    batch.run(study, tmp_path / "seq", client="sequential", progress=False)
    assert files(tmp_path / "dask") == files(tmp_path / "seq")


def test_killing_a_worker_mid_batch_still_completes_every_job(cluster, tmp_path):
    study = jobs(40, motion="shaving")
    workers = list(cluster.scheduler_info()["workers"])
    assert len(workers) == 2
    pids = cluster.run(os.getpid)

    def kill_one_when_started():
        # After the first job files appear, one worker's process is killed (SIGKILL).
        deadline = time.time() + 60
        while time.time() < deadline and len(list((tmp_path).glob("*.json"))) < 3:
            time.sleep(0.005)
        os.kill(pids[workers[0]], signal.SIGKILL)

    import threading

    killer = threading.Thread(target=kill_one_when_started)
    killer.start()
    table = batch.run(study, tmp_path, client=cluster, retries=3, progress=False)
    killer.join()
    assert len(table) == 40
    assert set(table["status"]) <= {"ok", "resumed"}, table["status"].value_counts()
    assert len(files(tmp_path)) == 40
    # The kill took effect: the nanny replaced the dead worker (a new address).
    cluster.wait_for_workers(2, timeout=60)
    assert set(cluster.scheduler_info()["workers"]) != set(workers)


def test_an_interrupted_batch_resumes_without_redoing_finished_jobs(tmp_path):
    study = jobs(30, motion="shaving")
    spec = tmp_path / "jobs.json"
    spec.write_text(json.dumps(study))
    out = tmp_path / "out"
    script = (
        "import json, sys, manus\n"
        "manus.batch.run(json.load(open(sys.argv[1])), sys.argv[2], client='sequential', progress=False)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script, str(spec), str(out)])
    deadline = time.time() + 120
    while time.time() < deadline and len(list(out.glob("*.json"))) < 5:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    finished = {p.name: p.stat().st_mtime_ns for p in out.glob("*.json")}
    assert 5 <= len(finished) < 30, "the batch was not interrupted mid-way"
    # No half-written job file: every file there is a whole record (atomic writes).
    for name in finished:
        json.loads((out / name).read_text())
    table = batch.run(study, out, client="sequential", progress=False)
    assert (table["status"] == "resumed").sum() == len(finished)
    assert (table["status"] == "ok").sum() == 30 - len(finished)
    for name, mtime in finished.items():
        assert (out / name).stat().st_mtime_ns == mtime, f"{name} was redone"
