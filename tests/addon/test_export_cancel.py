# Cancellable export: export_scene(should_cancel=...) stops between objects and mesh phases with
# ExportCancelled (not an ExportError), and the engine wires it to RenderEngine.test_break.
# Progress is measured by counting the work done (meshes extracted, lights recorded), never time.
import bpy
import numpy as np
import pytest

from restir_addon import engine as engine_mod
from restir_addon import native
from restir_addon.export import ExportCancelled, ExportError, export_scene
from restir_addon.export import light as light_mod
from restir_addon.export import mesh as mesh_mod
from restir_test_helpers import add_camera, link, requires_native, setup_render

N_MESHES = 300


def _many_meshes(scene, n=N_MESHES):
    """n separate mesh objects, each with its own 2-triangle mesh (nothing deduplicated)."""
    add_camera()
    for k in range(n):
        me = bpy.data.meshes.new(f"M{k}")
        me.from_pydata([(k, 0, 0), (k + 1, 0, 0), (k + 1, 1, 0), (k, 1, 0)], [], [(0, 1, 2, 3)])
        link(bpy.data.objects.new(f"M{k}", me), scene)


def _many_lights(scene, n=5000):
    add_camera()
    me = bpy.data.meshes.new("Points")
    me.vertices.add(n)
    me.vertices.foreach_set("co", np.random.default_rng(0).uniform(-5, 5, 3 * n).astype(np.float32))
    parent = link(bpy.data.objects.new("Points", me), scene)
    parent.instance_type = "VERTS"
    lamp = link(bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT")), scene)
    lamp.parent = parent


class _CancelAfter:
    """should_cancel that answers True from its k-th call on, counting the calls."""

    def __init__(self, k):
        self.k, self.calls = k, 0

    def __call__(self):
        self.calls += 1
        return self.calls >= self.k


@pytest.fixture
def extracted(monkeypatch):
    """Names of the meshes extract_mesh finished."""
    done = []
    real = mesh_mod.extract_mesh

    def spy(mesh, *a, **k):
        md = real(mesh, *a, **k)
        done.append(mesh.name)
        return md

    from restir_addon.export import depsgraph as dg_mod
    monkeypatch.setattr(dg_mod, "extract_mesh", spy)
    return done


def _export(should_cancel=None):
    dg = bpy.context.evaluated_depsgraph_get()
    return export_scene(dg, 32, 32, should_cancel=should_cancel)


def test_cancel_stops_after_a_few_meshes(scene, extracted):
    _many_meshes(scene)
    cancel = _CancelAfter(3)
    with pytest.raises(ExportCancelled) as err:
        _export(cancel)
    assert not isinstance(err.value, ExportError)
    assert cancel.calls == 3
    # Polls come before each mesh and between its phases: at most 2 meshes finished, of 300.
    assert len(extracted) <= 2


def test_no_cancel_exports_everything_and_polls_often(scene, extracted):
    _many_meshes(scene)
    never = _CancelAfter(10 ** 9)
    sd = _export(never)
    assert len(sd.meshes) == N_MESHES and len(extracted) == N_MESHES
    # At least one poll per mesh extraction: Esc is seen within one mesh's export.
    assert never.calls >= N_MESHES
    assert len(_export().meshes) == N_MESHES  # should_cancel is optional


def test_cancel_between_light_instances(scene, monkeypatch):
    _many_lights(scene)
    recorded = []
    real_add = light_mod.LightBatch.add

    def add(self, *a, **k):
        recorded.append(1)
        return real_add(self, *a, **k)

    monkeypatch.setattr(light_mod.LightBatch, "add", add)
    converted = []
    real_convert = light_mod.LightBatch.convert
    monkeypatch.setattr(light_mod.LightBatch, "convert",
                        lambda self, *a, **k: converted.append(1) or real_convert(self, *a, **k))
    with pytest.raises(ExportCancelled):
        _export(_CancelAfter(2))
    # Polled every 64 instances: cancelled at the second poll, before instance 128 of 5001.
    assert len(recorded) < 128 and not converted
    recorded.clear()
    sd = _export(_CancelAfter(10 ** 9))
    assert len(sd.lights) == len(recorded) == 5001


def test_cancel_inside_a_mesh_extraction(scene, monkeypatch):
    _many_meshes(scene, n=1)
    reads = []
    real_foreach = mesh_mod._foreach
    monkeypatch.setattr(mesh_mod, "_foreach",
                        lambda *a: reads.append(a[1]) or real_foreach(*a))
    ob = bpy.data.objects["M0"]
    ob.data.uv_layers.new(name="UV")  # one more phase after the indices
    full = mesh_mod.extract_mesh(ob.data)
    n_full = len(reads)
    reads.clear()
    cancel = _CancelAfter(2)  # the poll after the triangle indices

    def check():
        if cancel():
            raise ExportCancelled("test")

    with pytest.raises(ExportCancelled):
        mesh_mod.extract_mesh(ob.data, check=check)
    assert full is not None and full.corner_uvs is not None
    assert 0 < len(reads) < n_full  # positions and indices read, UVs never


@requires_native
def test_engine_stops_at_export_on_test_break(scene, tmp_path, monkeypatch, extracted, capfd):
    """F12 with Esc during the export: no error, no native scene, few meshes exported. Blender's
    test_break cannot be overridden from Python, so the engine's should_cancel is checked to be
    test_break and replaced by one that cancels at its third poll."""
    _many_meshes(scene)
    setup_render(scene, 8, 8, samples=1, path=tmp_path / "img.exr")
    passed = []
    real_export = engine_mod.export_scene

    def export(*a, should_cancel=None, **k):
        passed.append(should_cancel)
        return real_export(*a, should_cancel=_CancelAfter(3), **k)

    built = []
    monkeypatch.setattr(engine_mod, "export_scene", export)
    monkeypatch.setattr(native, "build_native_scene", lambda *a, **k: built.append(1))
    bpy.ops.render.render(write_still=True)  # raises on an engine error
    assert len(passed) == 1 and "test_break" in repr(passed[0])  # <bpy_func RESTIR.test_break()>
    assert passed[0]() is False  # a real poll of Blender's break flag (no Esc here)
    assert len(extracted) <= 2 and not built
    out = capfd.readouterr()
    assert "Error" not in out.out + out.err


def test_engine_stops_in_the_bvh_build_on_test_break(scene, tmp_path, monkeypatch, capfd):
    """F12 with Esc while the native scene is built: the engine hands test_break to
    build_native_scene, whose commit runs on a worker thread and is cancelled inside Embree; the
    render ends without an error and no frame is rendered."""
    _many_meshes(scene, 20)
    setup_render(scene, 8, 8, samples=1, path=tmp_path / "img.exr")
    passed = []
    real_build = native.build_native_scene

    def build(*a, should_cancel=None, **k):
        passed.append(should_cancel)
        return real_build(*a, should_cancel=_CancelAfter(1), **k)

    sessions = []
    monkeypatch.setattr(native, "build_native_scene", build)
    monkeypatch.setattr(native, "restir_session", lambda *a, **k: sessions.append(1))
    bpy.ops.render.render(write_still=True)  # raises on an engine error
    assert len(passed) == 1 and "test_break" in repr(passed[0])
    assert not sessions
    out = capfd.readouterr()
    assert "Error" not in out.out + out.err


def test_build_native_scene_cancel_raises_build_cancelled(scene):
    _many_meshes(scene, 5)
    from restir_test_helpers import export
    sd = export(8, 8)
    with pytest.raises(native.BuildCancelled):
        native.build_native_scene(sd, should_cancel=lambda: True)
    s, report = native.build_native_scene(sd, should_cancel=lambda: False)
    assert s.committed
