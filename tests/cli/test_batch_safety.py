"""The batch runner against what issue 28's probe found: two runs into one ``--out-dir`` (the lock, and the
clean-up that never takes a live writer's file), an input changed with its old mtime restored (content
hashes in the manifest), a FIFO manifest, ``--scheduler`` addresses that refuse, never answer, answer junk
or are empty, and a retarget batch's shared inputs checked once."""

from __future__ import annotations

import hashlib
import http.server
import json
import os
import shutil
import socket
import struct
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from cli_run import one_error, run
from samples import REPO, bvh_sample, sample

LOCK = ".ik-viewer.lock"  # the lock's name in an out-dir, as the README gives it
TIMEOUT = 120  # seconds for a command run in a process of its own: a hang fails the test, not the suite


def python(code: str, *args: str | Path, **popen: object) -> subprocess.Popen[str]:
    """``python -c CODE ARGS...`` started with this tree on its path (``popen``: its pipes)."""
    return subprocess.Popen(
        [sys.executable, "-c", code, *map(str, args)], text=True, env={**os.environ, "PYTHONPATH": str(REPO)}, **popen
    )  # type: ignore[call-overload]


def database(root: Path) -> Path:
    db = root / "db"
    (db / "cmu").mkdir(parents=True)
    for name in ("07-walk.asf", "07_05-walk.amc"):
        shutil.copy(sample(f"cmu_07/{name}"), db / "cmu" / name)
    shutil.copy(bvh_sample("bvh_example.bvh"), db / "example.bvh")
    return db


def manifest(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]


# ---- one run at a time in an out-dir ----------------------------------------------------------------


HOLD_LOCK = """
import sys
from pathlib import Path
from ik_viewer.cli.batch.lock import OutDirLock
with OutDirLock(Path(sys.argv[1])):
    print("held", flush=True)
    sys.stdin.read()
"""


def test_a_second_run_into_a_locked_out_dir_refuses_naming_the_first(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    out.mkdir()
    first = python(HOLD_LOCK, out, stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        assert first.stdout is not None and first.stdout.readline() == "held\n"
        code, _, err = run(capsys, "convert", db, "--out-dir", out)
        line = one_error(err)
        assert code == 2 and f"PID {first.pid}" in line and str(out) in line
        assert sorted(p.name for p in out.iterdir()) == [LOCK]  # nothing written, no manifest
    finally:
        first.communicate("", timeout=TIMEOUT)
    assert not (out / LOCK).exists()  # the first let go of it and removed it
    code, _, err = run(capsys, "convert", db, "--out-dir", out)
    assert code == 0 and "2 done" in err, err
    assert not (out / LOCK).exists()


def test_while_one_batch_runs_another_into_its_out_dir_refuses(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    for k in range(40):  # enough files that the first run is still going when the second starts
        shutil.copy(db / "example.bvh", db / f"copy_{k:02d}.bvh")
    first = subprocess.Popen(
        [sys.executable, "-m", "ik_viewer", "convert", str(db), "--out-dir", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    try:
        for _ in range(100_000):  # until the first run has its manifest (it holds the lock by then)
            if (out / "manifest.jsonl").exists() or first.poll() is not None:
                break
            threading.Event().wait(0.01)
        code, _, err = run(capsys, "convert", db, "--out-dir", out)
        still_running = first.poll() is None
        _, first_err = first.communicate(timeout=TIMEOUT)
    finally:
        first.kill()
    assert still_running, "the first run ended before the second started; give it more files"
    assert code == 2 and f"PID {first.pid}" in one_error(err)
    assert first.returncode == 0 and "42 files: 42 done" in first_err, first_err  # the first undisturbed
    runs = [line for line in manifest(out) if "run" in line]
    assert len(runs) == 1  # the second wrote nothing


def test_a_lock_left_by_a_dead_run_is_taken_over(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    out.mkdir()
    dead = python("pass")
    dead.wait(timeout=TIMEOUT)
    (out / LOCK).write_text(f"{dead.pid}\n")  # what a killed run leaves: its PID, no live holder
    code, _, err = run(capsys, "convert", db, "--out-dir", out)
    assert code == 0 and "2 done" in err, err
    assert not (out / LOCK).exists()


WRITE_SLOWLY = """
import sys
from ik_viewer.files import atomic_files
with atomic_files(sys.argv[1]) as (f,):
    f.write(b"first half ")
    f.flush()
    print("writing", flush=True)
    sys.stdin.read()  # the rest comes when the test says
    f.write(b"second half")
"""


def test_the_clean_up_of_leftovers_never_removes_a_live_writers_file(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    out.mkdir()
    target = out / "example.bvh"
    writer = python(WRITE_SLOWLY, target, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert writer.stdout is not None and writer.stdout.readline() == "writing\n"
        (live,) = [p for p in out.iterdir() if p.name.startswith(".example.bvh.tmp-")]
        dead = out / ".example.bvh.tmp-killed01"  # a killed writer's: nobody holds it
        dead.write_text("half")
        code, _, err = run(capsys, "convert", db, "--out-dir", out)
        assert code == 0 and "2 done" in err, err
        assert live.exists() and not dead.exists()
    finally:
        _, werr = writer.communicate("", timeout=TIMEOUT)
    assert writer.returncode == 0, werr  # its rename found its file: no "cannot write"
    assert target.read_bytes() == b"first half second half"


# ---- an input changed with its old mtime restored ---------------------------------------------------


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_an_input_changed_with_its_old_mtime_restored_is_redone(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    clip = db / "example.bvh"
    assert run(capsys, "convert", db, "--out-dir", out)[0] == 0
    lines = [line for line in manifest(out) if "input" in line]
    assert {line["input"]: line["sources"][line["input"]]["sha256"] for line in lines} == {
        str(db / "cmu/07_05-walk.amc"): sha256(db / "cmu/07_05-walk.amc"),
        str(clip): sha256(clip),
    }
    st = clip.stat()
    text = clip.read_text()
    changed = text.replace("Frame Time: 0.033333\n", "Frame Time: 0.044444\n")
    assert changed != text and len(changed) == len(text)  # same size, other content
    clip.write_text(changed)
    os.utime(clip, ns=(st.st_atime_ns, st.st_mtime_ns))  # as cp -p, touch -r or rsync -t leave it
    code, _, err = run(capsys, "convert", db, "--out-dir", out)
    assert code == 0 and "1 done, 1 skipped" in err, err
    assert "0.044444" in (out / "example.bvh").read_text()
    os.chmod(clip, 0o600)  # its status changes, its content does not: kept
    code, _, err = run(capsys, "convert", db, "--out-dir", out)
    assert code == 0 and "0 done, 2 skipped" in err, err


def test_a_manifest_of_an_older_version_without_hashes_redoes_its_files(capsys, tmp_path):
    db, out = database(tmp_path), tmp_path / "out"
    assert run(capsys, "convert", db, "--out-dir", out)[0] == 0
    old = [{k: v for k, v in line.items() if k != "sources"} for line in manifest(out)]
    (out / "manifest.jsonl").write_text("".join(json.dumps(line) + "\n" for line in old))
    code, _, err = run(capsys, "convert", db, "--out-dir", out)
    assert code == 0 and "2 done, 0 skipped" in err, err
    assert "0 done, 2 skipped" in run(capsys, "convert", db, "--out-dir", out)[2]


def test_a_changed_shared_read_redoes_every_file(capsys, tmp_path):
    db, out = tmp_path / "db", tmp_path / "out"
    db.mkdir()
    shutil.copy(bvh_sample("cmu_12_01_walk.bvh"), db / "walk.bvh")
    mapping = tmp_path / "m.json"
    argv = ["retarget", db, "--to", bvh_sample("bvh_test2.bvh"), "--out-dir", out, "--map", mapping]
    saved = tmp_path / "auto.json"
    one = ["retarget", db / "walk.bvh", "--to", bvh_sample("bvh_test2.bvh"), "--out", tmp_path / "w.bvh"]
    assert run(capsys, *one, "--save-map", saved)[0] == 0
    shutil.copy(saved, mapping)
    assert run(capsys, *argv)[0] == 0
    st = mapping.stat()
    pairs = json.loads(mapping.read_text())["map"]
    pairs.pop(next(k for k, v in pairs.items() if v in ("Head", "head", "Neck", "neck")))  # one entry less
    mapping.write_text(json.dumps({"map": pairs}))
    os.utime(mapping, ns=(st.st_atime_ns, st.st_mtime_ns))
    code, _, err = run(capsys, *argv)
    assert code == 0 and "1 done, 0 skipped" in err, err


# ---- a FIFO manifest ------------------------------------------------------------------------------


@pytest.mark.parametrize("force", [[], ["--force"]])
def test_a_fifo_manifest_is_refused_without_waiting(tmp_path, force):
    db, out = database(tmp_path), tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / "manifest.jsonl")
    r = subprocess.run(
        [sys.executable, "-m", "ik_viewer", "convert", str(db), "--out-dir", str(out), *force],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        timeout=TIMEOUT,
    )
    assert r.returncode == 2 and "a FIFO" in one_error(r.stderr) and "manifest.jsonl" in r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["manifest.jsonl"]


# ---- --scheduler ------------------------------------------------------------------------------------


@pytest.mark.parametrize("where", [["--out-dir", "o"], ["--out", "o.bvh"]])
def test_an_empty_scheduler_is_an_error(capsys, tmp_path, where):
    os.chdir(tmp_path)
    code, _, err = run(capsys, "convert", bvh_sample("bvh_example.bvh"), *where, "--scheduler", "")
    assert code == 2 and "--scheduler" in one_error(err)
    assert list(tmp_path.iterdir()) == []


class Server:
    """A TCP server on 127.0.0.1 that accepts, counts connections and sends ``greeting`` (maybe nothing) on the
    first and ``later`` on the others, then never answers (or, ``hang_up``, closes every connection after the
    first); closed at the end."""

    def __init__(self, greeting: bytes, hang_up: bool = False, later: bytes | None = None) -> None:
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.greeting = greeting
        self.hang_up = hang_up
        self.later = greeting if later is None else later
        self.accepted = 0
        self.held: list[socket.socket] = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.accepted += 1
            self.held.append(conn)
            greeting = self.greeting if self.accepted == 1 else self.later
            if greeting:
                conn.sendall(greeting)
            if self.hang_up and self.accepted > 1:  # the probe's connection is kept, Dask's is closed
                conn.close()

    def close(self) -> None:
        self.sock.close()
        for conn in self.held:
            conn.close()


@pytest.fixture
def silent_server() -> Iterator[Server]:
    server = Server(b"")
    yield server
    server.close()


def batch_on(address: str, tmp_path: Path, seconds: float | None) -> subprocess.CompletedProcess[str]:
    """``convert --out-dir --scheduler ADDRESS`` in a process of its own (what it prints at exit counts too),
    with the runner's own connect timeout set to ``seconds`` (None: as shipped)."""
    db = database(tmp_path)
    setting = f"executors.CONNECT_SECONDS = {seconds!r}; " if seconds is not None else ""
    code = (
        "import sys; from ik_viewer.cli import main; from ik_viewer.cli.batch import executors; "
        f"{setting}sys.exit(main(['convert', {str(db)!r}, '--out-dir', {str(tmp_path / 'o')!r}, "
        f"'--scheduler', {address!r}]))"
    )
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        timeout=TIMEOUT,
    )


def only_one_error_line(r: subprocess.CompletedProcess[str]) -> str:
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and "Exception ignored" not in r.stderr, r.stderr
    return one_error(r.stderr)


def test_a_scheduler_port_that_accepts_and_never_answers_is_one_error(tmp_path, silent_server):
    pytest.importorskip("distributed", reason="pip install -e '.[cluster]'")
    r = batch_on(f"tcp://127.0.0.1:{silent_server.port}", tmp_path, 1.0)
    line = only_one_error_line(r)
    assert "cannot reach the Dask scheduler" in line and "no Dask handshake within 1 s" in line
    assert silent_server.accepted >= 1  # it did connect, and came back


@pytest.mark.parametrize(
    "greeting, said",
    [
        (struct.pack("Q", 200), "no Dask handshake within 1 s"),  # a length, and then nothing
        (struct.pack("Q", 16) + b"x" * 16, "not as a Dask scheduler does"),  # a length, and then junk
    ],
    ids=["a length then nothing", "junk frames"],
)
def test_a_port_that_stops_half_way_or_sends_junk_frames_is_one_error(tmp_path, greeting, said):
    pytest.importorskip("distributed", reason="pip install -e '.[cluster]'")
    server = Server(greeting)
    try:
        r = batch_on(f"tcp://127.0.0.1:{server.port}", tmp_path, 1.0)
    finally:
        server.close()
    assert said in only_one_error_line(r)


@pytest.fixture
def http_server() -> Iterator[int]:
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server.server_address[1]
    server.shutdown()
    server.server_close()


def test_an_http_server_as_the_scheduler_is_one_error_and_nothing_after(tmp_path, http_server):
    pytest.importorskip("distributed", reason="pip install -e '.[cluster]'")
    r = batch_on(f"tcp://127.0.0.1:{http_server}", tmp_path, 1.0)
    line = only_one_error_line(r)
    assert "cannot reach the Dask scheduler" in line and "allocate" not in r.stderr


def test_a_port_that_answers_junk_at_once_is_one_error(tmp_path):
    pytest.importorskip("distributed", reason="pip install -e '.[cluster]'")
    server = Server(b"HTTP/1.0 400 Bad request\r\n\r\n")  # what an HTTP server answers to Dask's handshake
    try:
        r = batch_on(f"tcp://127.0.0.1:{server.port}", tmp_path, None)  # the shipped 10 s: not waited for
    finally:
        server.close()
    line = only_one_error_line(r)
    assert "not as a Dask scheduler does" in line and "allocate" not in r.stderr


def dask_handshake() -> bytes:
    """What a Dask scheduler sends first on every connection (``distributed.comm.tcp``'s framing of a
    msgpack map), built here by hand."""
    import msgpack

    body = msgpack.packb({"compression": None, "python": list(sys.version_info[:3]), "pickle-protocol": 5})
    frames = struct.pack("QQ", 1, len(body)) + body
    return struct.pack("Q", len(frames)) + frames


@pytest.mark.parametrize("then", ["silence", "hang up", "junk"])
def test_a_scheduler_that_fails_after_its_handshake_is_one_line_and_nothing_after_it(tmp_path, then):
    pytest.importorskip("distributed", reason="pip install -e '.[cluster]'")
    junk = struct.pack("Q", 16) + b"x" * 16  # Dask's own connection reads it as frames, and raises
    server = Server(dask_handshake(), hang_up=then == "hang up", later=junk if then == "junk" else None)
    try:
        r = batch_on(f"tcp://127.0.0.1:{server.port}", tmp_path, 1.0)
    finally:
        server.close()
    line = only_one_error_line(r)  # and no Client.__del__ lines at exit
    assert f"cannot reach the Dask scheduler at tcp://127.0.0.1:{server.port}: " in line
    assert not line.endswith(": ")
    assert server.accepted >= 2  # the probe, then Dask's own connection


def test_no_scheduler_at_the_port_is_one_line_and_nothing_after_it(tmp_path):
    pytest.importorskip("distributed", reason="pip install -e '.[cluster]'")
    with socket.create_server(("127.0.0.1", 0)) as s:
        port = s.getsockname()[1]  # closed again: nothing listens there
    line = only_one_error_line(batch_on(f"tcp://127.0.0.1:{port}", tmp_path, None))
    assert f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}" in line


# ---- a retarget batch's shared inputs -------------------------------------------------------------


def retarget_batch(tmp_path: Path, mapping: Path) -> list[str | Path]:
    db = tmp_path / "db"
    db.mkdir()
    for k in range(3):
        shutil.copy(bvh_sample("cmu_12_01_walk.bvh"), db / f"walk{k}.bvh")
    return ["retarget", db, "--to", bvh_sample("bvh_test2.bvh"), "--out-dir", tmp_path / "out", "--map", mapping]


def test_a_retarget_batch_with_a_broken_map_is_one_error_before_the_run(capsys, tmp_path):
    mapping = tmp_path / "m.json"
    mapping.write_text('{"map": [')
    code, _, err = run(capsys, *retarget_batch(tmp_path, mapping))
    assert code == 2 and str(mapping) in one_error(err)
    assert not (tmp_path / "out").exists()


def test_a_map_of_forty_thousand_unknown_names_is_a_short_error(capsys, tmp_path):
    mapping = tmp_path / "m.json"
    mapping.write_text(json.dumps({"map": {f"s{k}": f"t{k}" for k in range(40_000)}}))
    code, _, err = run(capsys, *retarget_batch(tmp_path, mapping))  # the target's names: checked once
    line = one_error(err)
    assert code == 2 and "'t0'" in line and "40000" in line and len(line) < 1000
    assert not (tmp_path / "out").exists()
    out = tmp_path / "one.bvh"
    walk = bvh_sample("cmu_12_01_walk.bvh")
    code, _, err = run(capsys, "retarget", walk, "--to", bvh_sample("bvh_test2.bvh"), "--out", out, "--map", mapping)
    line = one_error(err)  # one file: the map's own message, both sides
    assert code == 2 and "'s0'" in line and "80000" in line and len(line) < 2000
    assert not out.exists()
