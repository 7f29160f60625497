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


def png_rgb(data):
    """The pixels of an 8-bit RGB PNG (no interlace), decoded here."""
    import struct
    import zlib

    chunks, i = [], 8
    while i < len(data):
        n, = struct.unpack(">I", data[i:i + 4])
        kind = data[i + 4:i + 8]
        if kind == b"IHDR":
            w, h, depth, color = struct.unpack(">IIBB", data[i + 8:i + 18])
            assert (depth, color) == (8, 2)
        if kind == b"IDAT":
            chunks.append(data[i + 8:i + 8 + n])
        i += 12 + n
    raw = zlib.decompress(b"".join(chunks))
    stride, bpp = w * 3, 3
    out = np.zeros((h, stride), np.int64)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw, np.uint8, stride, y * (stride + 1) + 1).astype(np.int64)
        up = out[y - 1] if y else np.zeros(stride, np.int64)
        row = np.zeros(stride, np.int64)
        for x in range(stride):
            left = row[x - bpp] if x >= bpp else 0
            ul = up[x - bpp] if x >= bpp else 0
            if f == 0:
                pred = 0
            elif f == 1:
                pred = left
            elif f == 2:
                pred = up[x]
            elif f == 3:
                pred = (left + up[x]) // 2
            else:
                pa, pb, pc = abs(up[x] - ul), abs(left - ul), abs(left + up[x] - 2 * ul)
                pred = left if pa <= pb and pa <= pc else (up[x] if pb <= pc else ul)
            row[x] = (line[x] + pred) & 255
        out[y] = row
    return out.reshape(h, w, 3).astype(np.uint8)


def test_rgb_is_the_png(tmp_path):
    img = rm.Scene(rm.sphere(1) | rm.plane(offset=-1)).render(width=40, height=30, backend="cpu")
    assert img.rgb.std() > 1  # something is in the picture
    path = tmp_path / "x.png"
    img.save(path)
    assert np.array_equal(png_rgb(path.read_bytes()), img.rgb)


def test_auto_says_what_it_chose():
    img = rm.Scene(rm.sphere(1)).render(width=8, height=8)
    assert img.backend in ("cpu", "gpu")
    if img.backend == "cpu":
        assert any("backend auto" in n for n in img.notices)


def ticks_while(f):
    """How often another thread ticked (every millisecond it can run) while
    `f` ran, and how long `f` took."""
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
    f()
    end = time.perf_counter()
    stop.set()
    t.join()
    return sum(start < x < end for x in ticks), end - start


def test_the_gil_is_released_while_evaluating():
    shape = rm.union(*[rm.sphere(0.1).translate([i * 0.3, 0, 0]) for i in range(40)], k=0.05)
    points = np.random.default_rng(0).uniform(-2, 14, (2_000_000, 3)).astype(np.float32)
    n, seconds = ticks_while(lambda: shape(points))
    assert seconds > 0.05, "the evaluation was too short to tell"
    # Held GIL: no tick at all in between (a waiting thread gets it only
    # every 5 ms, and then the call holds it again); released: about one a
    # millisecond.
    assert n >= 0.2 * seconds / 0.001, (n, seconds)


def test_the_gil_is_released_while_rendering():
    scene = rm.Scene(rm.union(*[rm.sphere(0.2).translate([i * 0.5 - 2, 0, 0]) for i in range(9)]))
    n, seconds = ticks_while(lambda: scene.render(width=320, height=240, samples=2, backend="cpu"))
    assert n >= 0.2 * seconds / 0.001, (n, seconds)


@pytest.mark.skipif(os.environ.get("RAYMARCH_PY_GPU_TEST") != "1" or not rm.has_gpu(),
                    reason="set RAYMARCH_PY_GPU_TEST=1 to render on the GPU (lavapipe compiles the shader for a minute)")
def test_gpu_backend_renders_the_cpus_picture(repo):
    scene = rm.load(repo / "scenes" / "showcase.json")
    try:
        g = scene.render(width=64, height=36, backend="gpu")
    except RuntimeError as e:
        pytest.skip(f"no GPU adapter: {e}")
    c = scene.render(width=64, height=36, backend="cpu")
    assert g.backend == "gpu"
    assert np.abs(g.rgb.astype(int) - c.rgb.astype(int)).max() <= 2
