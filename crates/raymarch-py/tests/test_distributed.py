"""Frames on a Dask cluster: the same bytes as `raymarch render --frames`,
and a worker killed mid-run loses no frame and leaves no partial file."""

import os
import signal
import subprocess
import threading
import time

import pytest

distributed = pytest.importorskip("distributed")

import raymarch as rm  # noqa: E402
from raymarch.distributed import render_frames  # noqa: E402

SIZE = ["--width", "192", "--height", "108"]


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=40)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def reference(repo, cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli")
    subprocess.run([cli, "render", str(repo / "scenes" / "animated.json"), "-o", str(out / "f_%04d.png"),
                    "--backend", "cpu", "--frames", "0..7", *SIZE], check=True, capture_output=True)
    return {i: (out / f"f_{i:04d}.png").read_bytes() for i in range(8)}


def test_eight_frames_on_two_workers_are_the_clis(repo, client, reference, tmp_path):
    report = render_frames(repo / "scenes" / "animated.json", "0..7", str(tmp_path / "f_%04d.png"), client,
                           width=192, height=108)
    assert report.ok, report.failed
    assert sorted(report.rendered) == list(range(8)) and not report.skipped
    assert len({w for w, _ in report.workers.values()}) == 2, report.workers
    for i in range(8):
        assert (tmp_path / f"f_{i:04d}.png").read_bytes() == reference[i], i
    assert sorted(os.listdir(tmp_path)) == [f"f_{i:04d}.png" for i in range(8)]
    # Run again: every frame is there, none is rendered twice.
    again = render_frames(repo / "scenes" / "animated.json", "0..7", str(tmp_path / "f_%04d.png"), client,
                          width=192, height=108)
    assert sorted(again.skipped) == list(range(8)) and not again.rendered


def test_shipped_meshes_render_the_same(repo, client, tmp_path):
    scene = rm.load(repo / "scenes" / "mesh.json")
    a = render_frames(scene, "0..1", str(tmp_path / "a_%d.png"), client, width=64, height=36, files="ship")
    b = render_frames(scene, "0..1", str(tmp_path / "b_%d.png"), client, width=64, height=36)
    assert a.ok and b.ok, (a.failed, b.failed)
    for i in range(2):
        assert (tmp_path / f"a_{i}.png").read_bytes() == (tmp_path / f"b_{i}.png").read_bytes()


def test_a_worker_killed_mid_run_loses_no_frame(repo, client, reference, tmp_path):
    pattern = str(tmp_path / "f_%04d.png")
    result = {}

    def run():
        # One thread per render: each frame takes long enough to be killed in.
        result["report"] = render_frames(repo / "scenes" / "animated.json", "0..7", pattern, client,
                                         width=192, height=108, threads=1)

    t = threading.Thread(target=run)
    t.start()
    killed = None
    deadline = time.time() + 60
    while killed is None and time.time() < deadline:
        busy = [w for w, keys in client.processing().items() if keys]
        done = [f for f in os.listdir(tmp_path) if f.endswith(".png") and not f.startswith(".")]
        if busy and done:
            pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
            finished_at_kill = {f: os.stat(tmp_path / f).st_mtime_ns for f in done}
            os.kill(pid, signal.SIGKILL)
            killed = busy[0]
        time.sleep(0.01)
    t.join(120)
    assert killed, "no worker was busy after a first frame"
    assert len(finished_at_kill) < 8, "every frame was done before the kill"
    report = result["report"]
    assert report.ok, report.failed
    for i in range(8):
        assert (tmp_path / f"f_{i:04d}.png").read_bytes() == reference[i], i
    # No half-written file: only the eight frames, no staging folder left.
    assert sorted(os.listdir(tmp_path)) == [f"f_{i:04d}.png" for i in range(8)]
    # Frames finished before the kill were not rendered again.
    for f, mtime in finished_at_kill.items():
        assert os.stat(tmp_path / f).st_mtime_ns == mtime, f
    client.wait_for_workers(2, timeout=60)


def test_bad_arguments_raise_before_any_task(repo, client, tmp_path):
    with pytest.raises(ValueError, match="frame number pattern"):
        render_frames(repo / "scenes" / "animated.json", "0..1", str(tmp_path / "x.png"), client)
    with pytest.raises(ValueError, match="does not exist"):
        render_frames(repo / "scenes" / "animated.json", "0..1", str(tmp_path / "no" / "x_%d.png"), client)
    with pytest.raises(ValueError, match="render.width"):
        render_frames(repo / "scenes" / "animated.json", "0..1", str(tmp_path / "x_%d.png"), client, width=0)
    with pytest.raises(ValueError, match="expected a frame range"):
        render_frames(repo / "scenes" / "animated.json", "zero..7", str(tmp_path / "x_%d.png"), client)
    assert os.listdir(tmp_path) == []
