"""The batch runner on a Dask cluster (``--scheduler``): a scheduler and two worker processes on 127.0.0.1,
started here and stopped at the end. The cluster's outputs are the local pool's byte for byte, every file
has its manifest line, a worker killed in the middle of a file has that file redone elsewhere with no half
file left, and a run again skips everything."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from samples import REPO, bvh_sample, sample

pytestmark = pytest.mark.slow  # seconds each: a real scheduler and workers

distributed = pytest.importorskip("distributed", reason="the cluster extra: pip install -e '.[test,cluster]'")

TIMEOUT = 120  # seconds for any one command; a hang fails the test instead of stopping the suite


@pytest.fixture(scope="module")
def scheduler():
    """The address of a loopback cluster of two worker processes, one thread each."""
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address=None,
        timeout=60,
    )
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close(timeout=30)


def database(root: Path) -> Path:
    db = root / "db"
    acclaim = {"cmu_07": ["07-walk.asf", "07_05-walk.amc"], "crlf_walk": ["walk.asf", "walk_01.amc"]}
    for folder, names in acclaim.items():
        (db / folder).mkdir(parents=True)
        for name in names:
            shutil.copy(sample(f"{folder}/{name}"), db / folder / name)
    (db / "bvh").mkdir()
    for name in ("bvh_example.bvh", "cmu_12_01_walk.bvh"):
        shutil.copy(bvh_sample(name), db / "bvh" / name)
    return db


def cli(*argv: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ik_viewer", *map(str, argv)],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        timeout=TIMEOUT,
    )


def outputs(out: Path) -> dict[str, bytes]:
    files = [p for p in sorted(out.rglob("*")) if p.is_file() and p.suffix != ".jsonl"]
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in files}


def file_lines(out: Path) -> list[dict]:
    lines = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
    return [line for line in lines if "input" in line]


def test_the_cluster_writes_the_local_pools_bytes_and_a_rerun_skips_everything(scheduler, tmp_path):
    db = database(tmp_path)
    local, remote = tmp_path / "local", tmp_path / "cluster"
    r = cli("clean-feet", db, "--out-dir", local, "--jobs", "2")
    assert r.returncode == 0, r.stderr
    r = cli("clean-feet", db, "--out-dir", remote, "--scheduler", scheduler, "--json")
    assert r.returncode == 0, r.stderr
    assert len(outputs(local)) == 4 and outputs(remote) == outputs(local)
    lines = [json.loads(line) for line in r.stdout.splitlines()]
    assert lines == file_lines(remote) and len(lines) == 4 and {line["status"] for line in lines} == {"done"}
    run_line = json.loads((remote / "manifest.jsonl").read_text().splitlines()[0])
    assert run_line["where"] == scheduler and run_line["to_do"] == 4
    stamps = {p: p.stat().st_mtime_ns for p in remote.rglob("*.*") if p.suffix != ".jsonl"}
    r = cli("clean-feet", db, "--out-dir", remote, "--scheduler", scheduler)
    assert r.returncode == 0 and "4 files: 0 done, 4 skipped, 0 failed" in r.stderr, r.stderr
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    assert [line["status"] for line in file_lines(remote)[4:]] == ["skipped"] * 4


def test_a_failing_file_on_the_cluster_fails_alone(scheduler, tmp_path):
    db = database(tmp_path)
    (db / "cmu_07/07_06-walk.amc").write_text("not a motion\n")
    r = cli("convert", db, "--out-dir", tmp_path / "out", "--scheduler", scheduler)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    errors = [line for line in r.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and "07_06-walk.amc:1:" in errors[0]
    assert sorted(line["status"] for line in file_lines(tmp_path / "out")) == ["done"] * 4 + ["error"]


def _die_writing(name: str, marker: str) -> None:
    """On a worker: the first time a temporary file of ``name`` is synced to disk, the worker is killed
    (SIGKILL: no clean-up runs), leaving its temporary file behind as a real crash would."""
    import signal

    from ik_viewer import files as _files

    real_os = os

    class Os:
        def __getattr__(self, attr: str) -> object:
            return getattr(real_os, attr)

        def fsync(self, fd: int) -> None:
            path = real_os.readlink(f"/proc/self/fd/{fd}")
            if Path(path).name.startswith(f".{name}.tmp-") and not real_os.path.exists(marker):
                Path(marker).write_text(str(real_os.getpid()))
                real_os.kill(real_os.getpid(), signal.SIGKILL)
            real_os.fsync(fd)

    _files.os = Os()  # type: ignore[assignment]


def test_a_worker_killed_in_the_middle_of_a_file_has_it_redone_elsewhere(scheduler, tmp_path):
    import cloudpickle

    db = database(tmp_path)
    local, remote = tmp_path / "local", tmp_path / "cluster"
    assert cli("clean-feet", db, "--out-dir", local).returncode == 0
    marker = tmp_path / "killed"
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    try:
        with distributed.Client(scheduler, timeout=30) as client:
            client.run(_die_writing, "07_05-walk.amc", str(marker))
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    r = cli("clean-feet", db, "--out-dir", remote, "--scheduler", scheduler)
    assert r.returncode == 0, r.stderr
    assert marker.exists()  # a worker did die on that file
    assert outputs(remote) == outputs(local)  # redone whole, and no temporary file left beside it
    assert not [p for p in remote.rglob(".*")]
    assert {line["status"] for line in file_lines(remote)} == {"done"} and len(file_lines(remote)) == 4
