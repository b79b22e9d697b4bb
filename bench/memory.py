"""Memory per emitter and per pixel of the native core, from the process's resident set size.

Each point is measured in a fresh process (so the allocator has nothing cached and the RSS
growth is the core's own allocations): the park's native scene at two emitter counts (slope = bytes per emitter, with the
BVH and light tables) and a ReSTIR session at two resolutions after one frame (slope = bytes per
pixel: reservoirs, G-buffers, film). Prints one JSON object.
"""

import gc
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import _restir_native as rn  # noqa: E402  (the benchmark measures the core directly)

from bench.scene import build_arrays, to_native  # noqa: E402


def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _point(kind, a, b=0):
    """One measurement in this (fresh) process: RSS growth of a scene of a emitters, or of a
    session of a x b pixels after one frame (scene of 10k emitters built before the baseline)."""
    if kind == "emitters":
        arrays = build_arrays(a)
        gc.collect()
        r0 = rss()
        scene = to_native(rn, arrays)  # noqa: F841  (alive while RSS is read)
        return rss() - r0
    scene = to_native(rn, build_arrays(10000))
    gc.collect()
    r0 = rss()
    sess = rn.RestirSession(a, b, rn.RestirParams())
    sess.set_scene(scene)
    sess.render_frame()
    return rss() - r0


def main(quick=False):
    import subprocess

    def run(*args):
        out = subprocess.run([sys.executable, os.path.abspath(__file__), "--point", *map(str, args)],
                             check=True, capture_output=True, text=True).stdout
        return int(out.strip().splitlines()[-1])

    counts = (2000, 20000) if quick else (10000, 200000)
    sizes = ((64, 36), (256, 144)) if quick else ((320, 180), (1280, 720))
    emit = [(n, run("emitters", n)) for n in counts]
    pix = [(w * h, run("pixels", w, h)) for w, h in sizes]
    out = {"emitters": emit, "pixels": pix,
           "bytes_per_emitter": (emit[1][1] - emit[0][1]) / (emit[1][0] - emit[0][0]),
           "bytes_per_pixel": (pix[1][1] - pix[0][1]) / (pix[1][0] - pix[0][0])}
    print(json.dumps(out))


if __name__ == "__main__":
    if "--point" in sys.argv:
        i = sys.argv.index("--point")
        print(_point(sys.argv[i + 1], *[int(x) for x in sys.argv[i + 2:]]))
    else:
        main("--quick" in sys.argv)
