"""Cancellable scene builds (Scene.cancel_commit, accel/embree_scene.h BuildCancelled): Esc during
Blender's "Building BVH" stops the build inside Embree's progress monitor instead of waiting
seconds for a million-triangle BVH, and leaves nothing broken behind."""
import threading

import numpy as np
import pytest

import _restir_native as rn

from _native_scene import add_mesh, add_plane, material, render


def big_scene(n_tris=1_500_000, seed=0):
    """A random triangle soup (no two triangles share a vertex): ~1 s of BVH build."""
    s = rn.Scene()
    rng = np.random.default_rng(seed)
    base = rng.uniform(-10, 10, (n_tris, 1, 3)).astype(np.float32)
    pos = (base + rng.uniform(-0.05, 0.05, (n_tris, 3, 3)).astype(np.float32)).reshape(-1, 3)
    idx = np.arange(3 * n_tris, dtype=np.int32).reshape(-1, 3)
    add_mesh(s, pos, idx, s.add_material(material()))
    return s


def test_a_cancel_before_commit_is_not_lost():
    s = big_scene(1000)
    s.cancel_commit()
    with pytest.raises(rn.BuildCancelled):
        s.commit()
    assert not s.committed
    # A cancelled Scene stays unusable: a second commit is refused, not half-built.
    with pytest.raises(Exception) as e:
        s.commit()
    assert not isinstance(e.value, rn.BuildCancelled)


def test_a_cancel_from_another_thread_stops_a_large_build():
    s = big_scene()
    box = {}

    def work():
        try:
            box["report"] = s.commit()
        except BaseException as exc:  # noqa: BLE001
            box["error"] = exc

    t = threading.Thread(target=work)
    t.start()
    s.cancel_commit()  # commit() released the GIL: this runs while it validates or builds
    t.join(60)
    assert not t.is_alive()
    assert isinstance(box.get("error"), rn.BuildCancelled), box
    assert not s.committed


def test_the_device_is_fine_after_a_cancelled_build():
    """Embree's shared device survives a cancelled build: the next Scene builds and renders, and
    its report carries no stale "cancelled" error."""
    s = big_scene(200_000)
    s.cancel_commit()
    with pytest.raises(rn.BuildCancelled):
        s.commit()
    ok = rn.Scene()
    add_plane(ok, ok.add_material(material(base=(0.5, 0.5, 0.5))))
    ok.set_world((1.0, 1.0, 1.0))
    report = ok.commit()
    assert not any("cancel" in w.lower() for w in report["warnings"]), report["warnings"]
    img = render(ok, 8, 8, spp=4)
    assert np.isfinite(img.rgb()).all() and img.rgb().mean() > 0.1
