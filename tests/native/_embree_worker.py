"""Subprocess worker for test_embree_process.py: imports in the order a mode asks for, renders a fixed
small scene with the native module and writes a JSON report (image hash, Embree version, the libembree
files mapped into the process).

    python _embree_worker.py MODE OUT.json
MODE: clean | bpy | embreex_first | embreex_only
(LD_PRELOAD, when wanted, is set by the caller.)
"""
import hashlib
import json
import os
import sys


def use_embreex():
    # Load embreex's own (renamed) Embree + TBB and really use them: build a scene and trace rays.
    import numpy as np
    from embreex import rtcore as rtc
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    dev = rtc.EmbreeDevice()
    sc = rtcs.EmbreeScene(dev)
    v = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], np.float32)
    TriangleMesh(sc, v)
    org = np.array([[0.2, 0.2, 1.0], [2.0, 2.0, 1.0]], np.float32)
    d = np.array([[0, 0, -1], [0, 0, -1]], np.float32)
    hits = sc.run(org, d)
    assert list(hits) == [0, -1], hits
    return dev, sc  # keep them alive during the render


def render():
    import numpy as np

    import _restir_native as rn

    here = os.path.dirname(os.path.abspath(__file__))
    sys.path.insert(0, here)
    from _native_scene import add_mesh, add_plane, look_at, material, params, uv_sphere

    s = rn.Scene()
    floor = s.add_material(material(kind=rn.MaterialKind.PRINCIPLED, base=(0.6, 0.6, 0.6), roughness=0.4))
    add_plane(s, floor, half=4.0)
    pos, idx = uv_sphere(0.4, 16, 32)
    pos = pos + np.array([0.0, 0.0, 0.5], np.float32)
    add_mesh(s, pos, idx, s.add_material(material(base=(0.8, 0.2, 0.2))), key=2)
    emit = s.add_material(material(kind=rn.MaterialKind.EMISSION, base=(0, 0, 0), emission=(3.0, 3.0, 3.0)))
    add_mesh(s, [(-1.0, 1.0, 0.5), (-0.5, 1.0, 0.5), (-0.75, 1.0, 1.0)], [(0, 1, 2)], emit, key=3)
    l = rn.Light()
    l.type = rn.LightType.POINT
    l.position = (1.0, -1.0, 2.0)
    l.radius = 0.2
    l.emission = (20.0, 20.0, 20.0)
    s.add_light(l)
    s.set_world((0.1, 0.1, 0.1))
    c = rn.Camera()
    c.world_from_camera = look_at((0.0, -3.0, 1.5), (0.0, 0.0, 0.4))
    c.half_width = c.half_height = 0.5
    s.set_camera(c)
    rep = s.commit()
    r = rn.ReferenceRenderer(s, 40, 40, params(seed=11, threads=2))
    r.render(0, 4, 0, r.num_tiles)
    out = np.zeros(40 * 40 * 4, np.float32)
    depth = np.zeros(40 * 40, np.float32)
    r.read_combined(out)
    r.read_depth(depth)
    return rn.version(), rep, out, depth


def mapped_embree_libraries():
    libs = set()
    with open("/proc/self/maps") as f:
        for line in f:
            parts = line.split()
            if len(parts) >= 6 and "libembree" in os.path.basename(parts[5]):
                libs.add(os.path.realpath(parts[5]))
    return sorted(libs)


def main():
    mode, out_path = sys.argv[1], sys.argv[2]
    keep = None
    if mode in ("embreex_first", "embreex_only"):
        keep = use_embreex()
    if mode in ("bpy", "embreex_first"):
        import bpy  # noqa: F401
    version, rep, combined, depth = render()
    if keep is not None:
        use_embreex()  # embreex still works after our renders
    report = {
        "mode": mode,
        "version": version,
        "warnings": rep["warnings"],
        "combined_sha256": hashlib.sha256(combined.tobytes()).hexdigest(),
        "depth_sha256": hashlib.sha256(depth.tobytes()).hexdigest(),
        "combined_mean": float(combined.reshape(-1, 4)[:, :3].mean()),
        "finite": bool(__import__("numpy").isfinite(combined).all()),
        "embree_libraries": mapped_embree_libraries(),
        "bpy_loaded": "bpy" in sys.modules,
    }
    with open(out_path, "w") as f:
        json.dump(report, f)


if __name__ == "__main__":
    main()
