"""The Python door's overhead on a render: `scene.render` + `save` against
`raymarch render` of the same file, same settings, same machine.

    python crates/raymarch-py/bench/render_overhead.py CLI [--scene scenes/showcase.json] [--repeat 5]

CLI is the path of the `raymarch` binary (a release build:
`cargo build --release -p raymarch-cli`). Prints the median wall time of
(a) the CLI process (start, load, compile, render, write the PNG),
(b) a Python process doing the same (`python -c`: start, import, load,
render, save), and (c) the in-process calls (load + render + save, import
and interpreter start excluded).
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import raymarch as rm


def median_time(f, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("cli")
    ap.add_argument("--scene", default="scenes/showcase.json")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--backend", default="cpu")
    a = ap.parse_args()
    out = os.path.join(tempfile.mkdtemp(), "x.png")
    cli = median_time(lambda: subprocess.run([a.cli, "render", a.scene, "-o", out, "--backend", a.backend],
                                             check=True, capture_output=True), a.repeat)
    code = (f"import raymarch as rm; rm.load({a.scene!r}).render(backend={a.backend!r}).save({out!r})")
    py_proc = median_time(lambda: subprocess.run([sys.executable, "-c", code], check=True), a.repeat)
    py_in = median_time(lambda: rm.load(a.scene).render(backend=a.backend).save(out), a.repeat)
    scene = rm.load(a.scene)
    render_only = median_time(lambda: scene.render(backend=a.backend), a.repeat)
    print(f"{a.scene}, backend {a.backend}, median of {a.repeat}, {os.cpu_count()} cores")
    print(f"  raymarch render (process)           {cli:8.3f} s")
    print(f"  python -c load+render+save (process) {py_proc:8.3f} s  ({(py_proc / cli - 1) * 100:+.1f} %)")
    print(f"  load+render+save in process          {py_in:8.3f} s  ({(py_in / cli - 1) * 100:+.1f} %)")
    print(f"  scene.render only                    {render_only:8.3f} s")


if __name__ == "__main__":
    main()
