"""scene.render is raymarch render: the same bytes. The GIL is released."""

import os
import subprocess
import threading
import time

import numpy as np
import pytest

import raymarch as rm


@pytest.mark.parametrize("name,args", [
    ("showcase.json", dict(width=160, height=90, samples=1)),
    ("csg.json", dict(width=96, height=64, samples=4)),
    ("mesh.json", dict(width=96, height=54, samples=1)),
])
def test_render_is_byte_identical_to_the_cli(repo, cli, tmp_path, name, args):
    path = repo / "scenes" / name
    out_cli = tmp_path / "cli.png"
    cmd = [cli, "render", str(path), "-o", str(out_cli), "--backend", "cpu",
           "--width", str(args["width"]), "--height", str(args["height"]), "--samples", str(args["samples"])]
    subprocess.run(cmd, check=True, capture_output=True)
    img = rm.load(path).render(backend="cpu", **args)
    out_py = tmp_path / "py.png"
    img.save(out_py)
    assert out_py.read_bytes() == out_cli.read_bytes()
    assert img.rgb.shape == (args["height"], args["width"], 3) and img.rgb.dtype == np.uint8
    assert img.depth.shape == (args["height"], args["width"]) and img.depth.dtype == np.float32
    assert img.normals.shape == (args["height"], args["width"], 3)
    assert img.steps.shape == (args["height"], args["width"]) and img.steps.dtype == np.uint32
    assert img.stats["width"] == args["width"] and img.backend == "cpu"


def test_a_frame_is_posed_as_the_cli_poses_it(repo, cli, tmp_path):
    path = repo / "scenes" / "animated.json"
    pattern = tmp_path / "f_%02d.png"
    subprocess.run([cli, "render", str(path), "-o", str(pattern), "--backend", "cpu", "--frames", "5..5",
                    "--fps", "12", "--width", "64", "--height", "36"], check=True, capture_output=True)
    img = rm.load(path).render(backend="cpu", frame=5, fps=12, width=64, height=36)
    img.save(tmp_path / "py.png")
    assert (tmp_path / "py.png").read_bytes() == (tmp_path / "f_05.png").read_bytes()
    assert img.time == np.float32(5 / 12)


def test_rgb_is_the_png(tmp_path):
    img = rm.Scene(rm.sphere(1) | rm.plane(offset=-1)).render(width=40, height=30, backend="cpu")
    assert img.rgb.std() > 1  # something is in the picture
    path = tmp_path / "x.png"
    img.save(path)
    import struct
    import zlib
    data = path.read_bytes()
    # decode the PNG's IDAT (8-bit RGB, filter bytes per row)
    chunks, i = [], 8
    while i < len(data):
        n, = struct.unpack(">I", data[i:i + 4])
        kind = data[i + 4:i + 8]
        if kind == b"IDAT":
            chunks.append(data[i + 8:i + 8 + n])
        i += 12 + n
    raw = zlib.decompress(b"".join(chunks))
    rows = np.frombuffer(raw, np.uint8).reshape(30, 1 + 40 * 3)
    assert np.all(rows[:, 0] == 0), "filters other than None; compare decoded with a PNG reader instead"
    assert np.array_equal(rows[:, 1:].reshape(30, 40, 3), img.rgb)


def test_auto_says_what_it_chose():
    img = rm.Scene(rm.sphere(1)).render(width=8, height=8)
    assert img.backend in ("cpu", "gpu")
    if img.backend == "cpu":
        assert any("backend auto" in n for n in img.notices)


def test_the_gil_is_released_while_evaluating():
    shape = rm.union(*[rm.sphere(0.1).translate([i * 0.3, 0, 0]) for i in range(40)], k=0.05)
    points = np.random.default_rng(0).uniform(-2, 14, (2_000_000, 3)).astype(np.float32)
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    time.sleep(0.05)
    start = time.perf_counter()
    shape(points)
    end = time.perf_counter()
    stop.set()
    t.join()
    during = [x for x in ticks if start < x < end]
    assert end - start > 0.05, "the evaluation was too short to tell"
    # Held GIL: no tick at all in between (a thread waits 5 ms for it);
    # released: about one tick a millisecond.
    assert len(during) >= 0.2 * (end - start) / 0.001, (len(during), end - start)


def test_the_gil_is_released_while_rendering():
    scene = rm.Scene(rm.union(*[rm.sphere(0.2).translate([i * 0.5 - 2, 0, 0]) for i in range(9)]))
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    start = time.perf_counter()
    scene.render(width=320, height=240, samples=2, backend="cpu")
    end = time.perf_counter()
    stop.set()
    t.join()
    during = [x for x in ticks if start < x < end]
    assert len(during) >= 0.2 * (end - start) / 0.001
