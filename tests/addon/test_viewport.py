# Viewport ("Rendered" shading) without a GPU: ViewportSession driven by real depsgraphs and
# depsgraph_update_post updates, checking the frames it produces (docs/viewport.md).
#
# Scene (built by script): 10 m white ground, a 1 m box at the origin, a small emissive quad,
# one point light at (2, 0, 3), camera 10 m above the origin looking down. Pixel values are
# compared with closed forms: a white diffuse floor under a point light of power P at height h
# has radiance P / (4 pi) * cos / d^2 / pi.
import math
import time

import bpy
import numpy as np
import pytest

from restir_addon import engine as engine_mod
from restir_addon import viewport as vp
from restir_addon.export import mesh as mesh_mod
from restir_test_helpers import add_camera, add_light, add_mesh, add_plane, black_world, \
    diffuse_material, requires_native

pytestmark = requires_native

W, H = 64, 48
PI = math.pi
LIGHT_P = 300.0
BOX_FACES = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]


def floor_radiance(light, p, power=LIGHT_P):
    """Closed-form radiance of the white diffuse floor at p lit by a point light."""
    d = np.subtract(light, p)
    d2 = float(d @ d)
    return power / (4 * PI) * (d[2] / math.sqrt(d2)) / d2 / PI


QUAD = [(-3, 1.5, 1.5), (-3, 2.0, 1.5), (-2.5, 2.0, 1.5), (-2.5, 1.5, 1.5)]
QUAD_L = 2.0  # Emission strength 2 = radiance 2 W/(m^2 sr) at colour 1


def quad_radiance(p):
    """Radiance of the white diffuse floor at p lit by the emissive quad (Lambert's formula)."""
    s = 0.0
    for i in range(4):
        a = np.subtract(QUAD[i], p).astype(float)
        b = np.subtract(QUAD[(i + 1) % 4], p).astype(float)
        a /= np.linalg.norm(a)
        b /= np.linalg.norm(b)
        c = np.cross(a, b)
        s += math.acos(max(-1.0, min(1.0, float(a @ b)))) * float(c[2] / np.linalg.norm(c))
    return QUAD_L * 0.5 * abs(s) / PI


def build_scene():
    black_world()
    white = diffuse_material()
    add_plane(size=10.0, material=white)
    box = add_mesh("Box", [(x, y, z) for x in (-.5, .5) for y in (-.5, .5) for z in (0, 1)],
                   BOX_FACES, materials=[white])
    glow = bpy.data.materials.new("Glow")
    nt = glow.node_tree
    nt.nodes.clear()
    e = nt.nodes.new("ShaderNodeEmission")
    e.inputs["Strength"].default_value = 2.0
    nt.links.new(e.outputs[0], nt.nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])
    # Faces down (-Z) over the far corner: a second, dim light source (emissive triangles).
    add_mesh("Quad", QUAD, [(0, 1, 2, 3)], materials=[glow])
    light = add_light("POINT", energy=LIGHT_P, location=(2, 0, 3), shadow_soft_size=0.02,
                      name="Lamp")
    cam = add_camera(location=(0, 0, 10))
    # RTXDI's 32 px spatial radius is for ~1080p; at 64x48 it spans the whole image (and biases
    # the core's output by several per cent, docs/viewport.md). Scale it to the image.
    bpy.context.scene.restir.spatial.sampling_radius = 4.0
    return box, light, cam


class Driver:
    """A ViewportSession plus the depsgraph_update_post recorder, as view_update would see it."""

    def __init__(self, recorder, cam, width=W, height=H, **kw):
        self.rec = recorder
        self.cam = cam
        self.vs = vp.ViewportSession(**kw)
        self.sync(view=True)

    def depsgraph(self):
        return bpy.context.evaluated_depsgraph_get()

    def view(self, width=W, height=H):
        return vp.view_from_camera_object(self.cam, width, height, self.depsgraph())

    def sync(self, view=False):
        dg = self.depsgraph()  # evaluates; the handler records the updates
        return self.vs.update(dg, self.view() if view else None, self.rec.take())

    def frames(self, n):
        stats = [self.vs.render_frame() for _ in range(n)]
        return stats

    def image(self):
        w, h = self.vs.display_size
        return self.vs.pixels().reshape(h, w, 4).copy()

    def pixel(self, p, img=None, r=1):
        """Mean RGB of the (2r+1)^2 window around the pixel that sees world point p."""
        img = self.image() if img is None else img
        x, y = project(self.vs.view, p)
        xi, yi = int(x), int(y)
        win = img[max(0, yi - r):yi + r + 1, max(0, xi - r):xi + r + 1, :3]
        return float(win.mean())


def project(view, p):
    """Film position (x right, y up, pixels, row 0 = bottom) of world point p."""
    cam_from_world = np.linalg.inv(view.matrix())
    q = cam_from_world @ np.array([*p, 1.0])
    if view.perspective:
        u, v = q[0] / -q[2], q[1] / -q[2]
    else:
        u, v = q[0], q[1]
    u = (u - view.shift_x) / view.half_width
    v = (v - view.shift_y) / view.half_height
    return (u + 1) * 0.5 * view.width, (v + 1) * 0.5 * view.height


@pytest.fixture
def rec():
    with vp.UpdateRecorder() as r:
        yield r


@pytest.fixture
def count_mesh_exports(monkeypatch):
    """Counts real calls of export.mesh.extract_mesh (independent of the session's counters)."""
    calls = []
    real = mesh_mod.extract_mesh

    def spy(mesh, *a, **kw):
        calls.append(mesh.name)
        return real(mesh, *a, **kw)

    monkeypatch.setattr(mesh_mod, "extract_mesh", spy)
    return calls


# ---- first frames ---------------------------------------------------------------------------------

def test_first_frames_accumulate_and_match_closed_form(scene, rec):
    _, _, cam = build_scene()
    d = Driver(rec, cam)
    stats = d.frames(8)
    assert [s["accumulated_frames"] for s in stats] == list(range(1, 9))
    assert stats[0]["temporal_reused"] == 0 and stats[1]["temporal_reused"] > 0.9 * W * H
    c = d.vs.counters
    assert c["mesh_exports"] == 3 and c["sessions"] == 1 and c["scene_builds"] == 1
    img = d.image()
    assert img.shape == (H, W, 4) and img.dtype == np.float32 and np.isfinite(img).all()
    assert img[..., 3].min() == pytest.approx(1.0)
    # Under the lamp and in the open: closed form (the quad adds < 2 % there).
    expected = floor_radiance((2, 0, 3), (2, 0, 0))
    assert d.pixel((2, 0, 0)) == pytest.approx(expected, rel=0.08)
    # The box shadow (ground at x = -1.1 lies in it) is far darker than the lit floor beside.
    assert d.pixel((-1.1, 0, 0)) < 0.15 * floor_radiance((2, 0, 3), (-1.1, 0, 0))
    print(f"\nsync {d.vs.timings['ms_sync']:.1f} ms, native scene build "
          f"{d.vs.timings['ms_build']:.2f} ms, frame {stats[-1]['ms_total']:.1f} ms")


def test_unchanged_depsgraph_keeps_accumulating_and_converges(scene, rec):
    _, _, cam = build_scene()
    d = Driver(rec, cam, max_frames=5)
    d.frames(3)
    bpy.context.view_layer.objects.active = cam  # no geometry, light or material change
    assert d.sync(view=True) is False
    s = d.frames(3)
    assert s[0]["accumulated_frames"] == 4 and s[1]["accumulated_frames"] == 5
    assert s[2] is None and d.vs.converged  # capped: no more work, no redraw requests
    assert d.vs.counters["scene_builds"] == 1


# ---- lights ----------------------------------------------------------------------------------------

def test_move_light_updates_only_light_data(scene, rec, count_mesh_exports):
    _, lamp, cam = build_scene()
    d = Driver(rec, cam)
    d.frames(6)
    before = d.image()
    exports = d.vs.counters["mesh_exports"]
    count_mesh_exports.clear()
    lamp.location = (-2, 0, 3)
    assert d.sync() is True
    s = d.frames(6)
    assert count_mesh_exports == [] and d.vs.counters["mesh_exports"] == exports
    assert d.vs.counters["scene_builds"] == 2 and d.vs.counters["sessions"] == 1
    # The new native Scene took every mesh, with its BVH, from the previous one.
    n_meshes = len(d.vs._scene_data.meshes)
    assert d.vs._assets.meshes_reused == n_meshes and d.vs._assets.meshes_built == n_meshes
    # Accumulation restarted; a scene edit restarts the history too (KEEP_HISTORY_ON_EDIT), and
    # reuse resumes on the next frame.
    assert s[0]["accumulated_frames"] == 1 and d.vs.counters["history_resets"] == 1
    assert s[0]["temporal_reused"] == 0 and s[1]["temporal_reused"] > 0.9 * W * H
    after = d.image()
    # The bright spot follows the lamp.
    assert d.pixel((2, 0, 0), before) > 3 * d.pixel((-2, 0, 0), before)
    assert d.pixel((-2, 0, 0), after) == pytest.approx(floor_radiance((-2, 0, 3), (-2, 0, 0)),
                                                         rel=0.08)
    # The incremental result is the from-scratch result (up to noise).
    fresh = Driver(rec, cam)
    fresh.frames(6)
    ref = fresh.image()[..., :3]
    assert np.abs(after[..., :3] - ref).mean() < 0.15 * np.abs(before[..., :3] - ref).mean()
    lum = after[..., :3].mean(-1)
    xs = np.arange(W)[None, :]
    assert (lum * xs).sum() / lum.sum() < W / 2 < ((before[..., :3].mean(-1) * xs).sum() /
                                                   before[..., :3].mean(-1).sum())


def test_light_strength_and_colour(scene, rec, count_mesh_exports):
    _, lamp, cam = build_scene()
    d = Driver(rec, cam)
    d.frames(8)
    base = d.pixel((2, 0, 0), r=2)
    count_mesh_exports.clear()
    lamp.data.energy = 4 * LIGHT_P
    d.sync()
    s = d.frames(8)
    assert s[0]["accumulated_frames"] == 1 and s[1]["temporal_reused"] > 0
    ratio = d.pixel((2, 0, 0), r=2) / base
    print(f"\nstrength x4 -> image x{ratio:.3f} under the lamp")
    assert 3.8 < ratio < 4.15
    lamp.data.color = (1, 0, 0)
    d.sync()
    d.frames(8)
    img = d.image()
    x, y = (int(v) for v in project(d.vs.view, (2, 0, 0)))
    r_, g_, b_ = img[y - 2:y + 3, x - 2:x + 3, :3].reshape(-1, 3).mean(0)
    assert r_ == pytest.approx(4 * base, rel=0.1) and g_ < 0.02 * r_ and b_ < 0.02 * r_
    assert count_mesh_exports == []


def test_light_delete_and_add(scene, rec):
    # With the history kept, reservoirs that point at a deleted light are killed by key (S28).
    _, lamp, cam = build_scene()
    d = Driver(rec, cam, keep_history_on_edit=True)
    d.frames(4)
    bpy.data.objects.remove(lamp)
    d.sync()
    s = d.frames(4)
    assert s[0]["reservoirs_invalidated"] > 0  # reservoirs that pointed at the lamp (S28)
    assert d.pixel((2, 0, 0)) < 0.05 * floor_radiance((2, 0, 3), (2, 0, 0))
    add_light("POINT", energy=LIGHT_P, location=(2, 0, 3), shadow_soft_size=0.02, name="Lamp")
    d.sync()
    d.frames(6)
    assert d.pixel((2, 0, 0)) == pytest.approx(floor_radiance((2, 0, 3), (2, 0, 0)), rel=0.08)


# ---- geometry ----------------------------------------------------------------------------------------

def test_mesh_edit_reexports_only_that_mesh(scene, rec, count_mesh_exports):
    box, _, cam = build_scene()
    d = Driver(rec, cam)
    d.frames(6)
    probe = (-2.2, 0, 0)  # lit now; inside the shadow of a 2 m box
    lit = d.pixel(probe)
    # The lamp and the dim emissive quad both light the probe (the quad adds ~9 %).
    assert lit == pytest.approx(floor_radiance((2, 0, 3), probe) + quad_radiance(probe), rel=0.1)
    count_mesh_exports.clear()
    for v in box.data.vertices:
        if v.co.z > 0.5:
            v.co.z = 2.0
    box.data.update()
    assert d.sync() is True
    assert count_mesh_exports == ["Box"] and d.vs.cache.exported == ["Box"]
    built, reused = d.vs._assets.meshes_built, d.vs._assets.meshes_reused
    d.frames(6)
    n_meshes = len(d.vs._scene_data.meshes)
    # Only the edited mesh got a new BVH; the others came from the previous Scene.
    assert d.vs._assets.meshes_built == built + 1
    assert d.vs._assets.meshes_reused == reused + n_meshes - 1
    assert d.pixel(probe) < 0.15 * lit
    # Moving the box (transform only) re-exports nothing and builds no mesh BVH.
    count_mesh_exports.clear()
    box.location.y = 0.1
    d.sync()
    d.frames(1)
    assert count_mesh_exports == [] and d.vs._assets.meshes_built == built + 1


def test_shared_mesh_is_exported_once(scene, rec, count_mesh_exports):
    box, _, cam = build_scene()
    twin = bpy.data.objects.new("Twin", box.data)
    twin.location = (2, -1.5, 0)
    bpy.context.scene.collection.objects.link(twin)
    d = Driver(rec, cam)
    assert sorted(count_mesh_exports) == ["Box", "Plane", "Quad"]
    count_mesh_exports.clear()
    box.data.vertices[0].co.x = -0.6
    box.data.update()
    d.sync()
    assert count_mesh_exports == ["Box"]
    assert len(d.vs._scene_data.instances) == 4 and len(d.vs._scene_data.meshes) == 3


def test_delete_box_removes_its_shadow(scene, rec, count_mesh_exports):
    box, _, cam = build_scene()
    d = Driver(rec, cam)
    d.frames(6)
    shadow = (-1.1, 0, 0)
    before = d.pixel(shadow)
    count_mesh_exports.clear()
    bpy.data.objects.remove(box)
    assert d.sync() is True
    assert count_mesh_exports == []  # nothing else re-exported
    assert "Box" not in [m.name for m in d.vs._scene_data.meshes]
    d.frames(6)
    after = d.pixel(shadow)
    # Same as a fresh viewport of the scene without the box.
    fresh = Driver(rec, cam)
    fresh.frames(6)
    expected = fresh.pixel(shadow)
    assert after == pytest.approx(expected, rel=0.08)
    assert before < 0.15 * after
    assert expected == pytest.approx(floor_radiance((2, 0, 3), shadow), rel=0.1)


@pytest.mark.parametrize("how", ["hide_viewport", "hide_set"])
def test_hide_and_unhide(scene, rec, how):
    box, _, cam = build_scene()
    d = Driver(rec, cam)
    d.frames(4)
    shadow = (-1.1, 0, 0)
    dark = d.pixel(shadow)
    hide = (lambda v: setattr(box, "hide_viewport", v)) if how == "hide_viewport" else box.hide_set
    hide(True)
    assert d.sync() is True
    assert len(d.vs._scene_data.instances) == 2
    d.frames(4)
    lit = d.pixel(shadow)
    assert dark < 0.15 * lit
    hide(False)
    assert d.sync() is True
    assert len(d.vs._scene_data.instances) == 3
    d.frames(4)
    assert d.pixel(shadow) < 0.15 * lit


def test_material_edit_reconverts_materials_only(scene, rec, count_mesh_exports):
    _, _, cam = build_scene()
    d = Driver(rec, cam)
    d.frames(6)
    base = d.pixel((2, 0, 0), r=2)
    conversions = d.vs.counters["material_conversions"]
    count_mesh_exports.clear()
    mat = bpy.data.materials["White"]
    mat.node_tree.nodes["Diffuse BSDF"].inputs["Color"].default_value = (0.5, 0.5, 0.5, 1)
    assert d.sync() is True
    assert d.vs.counters["material_conversions"] > conversions and count_mesh_exports == []
    d.frames(6)
    assert d.pixel((2, 0, 0), r=2) == pytest.approx(0.5 * base, rel=0.08)


# ---- camera / view -------------------------------------------------------------------------------------

def test_camera_move_keeps_history_and_shows_new_view(scene, rec, count_mesh_exports):
    _, _, cam = build_scene()
    # Unbiased reuse, so the kept-history image and a fresh session agree in expectation (Basic's
    # darkening grows with the history length and would differ between the two).
    bpy.context.scene.restir.temporal.bias_correction = "RAY_TRACED"
    bpy.context.scene.restir.spatial.bias_correction = "RAY_TRACED"
    # The pass after the move with the scene's settings (the navigation settings have their test).
    bpy.context.scene.restir.viewport_navigation = "SCENE"
    d = Driver(rec, cam)
    d.frames(6)
    old = d.image()
    count_mesh_exports.clear()
    cam.location = (1.0, 0.5, 10)
    d.sync(view=True)  # the viewport camera comes from the region, not from the scene
    s = d.frames(6)
    assert count_mesh_exports == []
    assert d.vs.counters["sessions"] == 1 and d.vs.counters["view_changes"] == 2
    # Navigation builds no Scene: the session's camera moved (RestirSession.set_camera).
    assert d.vs.counters["scene_builds"] == 1 and d.vs.counters["camera_updates"] == 2
    assert d.vs.counters["history_resets"] == 0 and d.vs.counters["scene_changes"] == 1
    # Temporal reuse continues through reprojection (no history reset) ...
    assert s[0]["accumulated_frames"] == 1
    assert s[0]["temporal_reused"] > 0.7 * W * H and s[0]["disoccluded"] > 0
    new = d.image()
    # ... and the image is the new view: equal to a fresh session there, unlike the old image.
    fresh = Driver(rec, cam)
    fresh.frames(6)
    ref = fresh.image()[..., :3]
    err_new = np.abs(new[..., :3] - ref).mean()
    err_old = np.abs(old[..., :3] - ref).mean()
    print(f"\nmean |new view - fresh| {err_new:.4f}, |old view - fresh| {err_old:.4f}")
    assert err_new < 0.25 * err_old
    # The box top (1 m closer than the floor) moved with the view.
    assert d.pixel((0, 0, 1), new) == pytest.approx(fresh.pixel((0, 0, 1), fresh.image()),
                                                    rel=0.1)


def test_navigation_passes_use_the_navigation_settings_until_the_view_stops(scene, rec):
    _, _, cam = build_scene()
    s = bpy.context.scene.restir
    assert s.viewport_navigation == "FAST"  # the default
    d = Driver(rec, cam)
    first = d.frames(3)
    # The first pass of a session is not navigation: the scene's settings (one BSDF ray per pixel).
    assert not d.vs.navigating and all(f["brdf_rays"] > 0 for f in first)
    assert d.vs.session.params.initial.num_local_light_samples == s.initial.num_local_light_samples
    for step in range(1, 4):
        cam.location = (0.2 * step, 0.1 * step, 10)
        d.sync(view=True)
        moving = d.vs.render_frame()
        # Fast without emission samples: no BSDF candidates, half the pixels (checkerboard).
        assert d.vs.navigating and moving["brdf_rays"] == 0
        assert moving["light_candidates"] <= 4 * (W * H // 2 + W)
        p = d.vs.session.params
        assert p.initial.num_local_light_samples == 4 and p.frame.emission_samples == 0
        assert moving["accumulated_frames"] == 1
    assert d.vs.counters["navigation_switches"] == 1
    # The view stops: the scene's settings return and the accumulation starts again without the
    # navigation pass; the temporal history carries on.
    still = d.frames(3)
    assert not d.vs.navigating and d.vs.counters["navigation_switches"] == 2
    assert [f["accumulated_frames"] for f in still] == [1, 2, 3]
    assert all(f["brdf_rays"] > 0 for f in still) and still[0]["temporal_reused"] > 0.5 * W * H
    assert d.vs.session.params.initial.num_local_light_samples == s.initial.num_local_light_samples
    assert d.vs.counters["param_updates"] == 0 and d.vs.counters["sessions"] == 1
    assert np.isfinite(d.image()).all()
    # Scene Settings: navigation passes are like any other.
    s.viewport_navigation = "SCENE"
    d.sync()
    cam.location = (0.0, 0.0, 10)
    d.sync(view=True)
    assert d.vs.render_frame()["brdf_rays"] > 0 and not d.vs.navigating
    # Reference mode has no Fast counterpart: no switch.
    s.viewport_navigation = "FAST"
    s.render_mode = "REFERENCE"
    d.sync()
    d.frames(1)
    cam.location = (0.3, 0.0, 10)
    d.sync(view=True)
    d.frames(1)
    assert not d.vs.navigating and d.vs.navigation_params is None


def test_resolution_change_makes_a_new_session(scene, rec):
    _, _, cam = build_scene()
    d = Driver(rec, cam)
    d.frames(2)
    d.vs.set_view(d.view(32, 24))
    s = d.frames(2)
    assert d.vs.counters["sessions"] == 2
    assert s[0]["temporal_reused"] == 0 and s[1]["temporal_reused"] > 0
    assert d.vs.pixels().shape == (32 * 24 * 4,)


# ---- settings ----------------------------------------------------------------------------------------

def test_settings_change_sets_params(scene, rec, count_mesh_exports):
    _, _, cam = build_scene()
    d = Driver(rec, cam)
    d.frames(4)
    count_mesh_exports.clear()
    builds = d.vs.counters["scene_builds"]
    bpy.context.scene.restir.temporal.max_history_length = 0
    assert d.sync() is True
    s = d.frames(2)
    assert d.vs.counters["param_updates"] == 1 and d.vs.counters["scene_builds"] == builds
    assert d.vs.session.params.temporal.max_history_length == 0
    assert s[0]["accumulated_frames"] == 1 and s[1]["temporal_reused"] == 0
    bpy.context.scene.restir.temporal.max_history_length = 20
    d.sync()
    assert d.frames(2)[1]["temporal_reused"] > 0
    # BRDF-only candidates cannot find a point light: only the emissive quad remains.
    bpy.context.scene.restir.render_mode = "BRDF"
    d.sync()
    d.frames(2)
    assert d.pixel((2, 0, 0)) < 0.05 * floor_radiance((2, 0, 3), (2, 0, 0))
    assert count_mesh_exports == [] and d.vs.counters["history_resets"] == 0


# ---- known core problems, visible in the viewport (xfail until the core is fixed) ------------------

@pytest.mark.xfail(strict=True, reason="BASIC bias correction (the SDK default) with permutation "
                   "sampling darkens the floor beside an occluder: the mirrored previous pixel is "
                   "shadowed and Basic assumes it could see the sample (0.107 instead of 0.184); "
                   "RAY_TRACED matches, see the test below")
def test_temporal_reuse_static_scene_matches_closed_form(scene, rec):
    _, lamp, cam = build_scene()
    lamp.location = (-2, 0, 3)
    bpy.context.scene.restir.resampling_mode = "TEMPORAL"
    bpy.context.scene.restir.temporal.bias_correction = "BASIC"  # the SDK default; ours is Ray traced
    d = Driver(rec, cam)
    d.frames(32)
    got, expected = d.pixel((2, 0, 0)), floor_radiance((-2, 0, 3), (2, 0, 0))
    print(f"\nTEMPORAL, 32 frames, floor at (2,0,0): {got:.3f}, closed form {expected:.3f}")
    assert got == pytest.approx(expected, rel=0.1)


def test_temporal_reuse_ray_traced_static_scene_matches_closed_form(scene, rec):
    _, lamp, cam = build_scene()
    lamp.location = (-2, 0, 3)
    bpy.context.scene.restir.resampling_mode = "TEMPORAL"
    bpy.context.scene.restir.temporal.bias_correction = "RAY_TRACED"
    d = Driver(rec, cam)
    d.frames(32)
    got, expected = d.pixel((2, 0, 0)), floor_radiance((-2, 0, 3), (2, 0, 0))
    print(f"\nTEMPORAL ray-traced, 32 frames, floor at (2,0,0): {got:.3f}, closed form {expected:.3f}")
    assert got == pytest.approx(expected, rel=0.1)


# ---- keeping the history through scene edits (not the default) -------------------------------------

def _edit_delete_box(box, lamp):
    bpy.data.objects.remove(box)
    return (-1.1, 0, 0)


def _edit_move_light(box, lamp):
    lamp.location = (-2, 0, 3)
    return (-2, 0, 0)


_BASIC_KEPT_HISTORY = pytest.mark.xfail(
    strict=True, reason="with Basic bias correction (the SDK default) and the temporal history kept "
    "through deleting an occluder, the image converges slowly to a wrong value (docs/viewport.md): "
    "Basic's bias on a history drawn for the old geometry. The Ray traced default matches")


@pytest.mark.parametrize("edit,bias", [
    (_edit_delete_box, "RAY_TRACED"), (_edit_move_light, "RAY_TRACED"),
    pytest.param(_edit_delete_box, "BASIC", marks=_BASIC_KEPT_HISTORY),
    # Moved light with Basic: 0.734 / 0.773 / 0.803 against 0.847 now that the history is
    # capped at 4 passes while averaging (it was 0.73 / 0.71 / 0.73 at 20): within 10 %.
    (_edit_move_light, "BASIC")],
    ids=["delete-occluder", "move-light", "delete-occluder-basic", "move-light-basic"])
def test_kept_history_after_edit_matches_fresh_session(scene, rec, edit, bias):
    bpy.context.scene.restir.temporal.bias_correction = bias
    bpy.context.scene.restir.spatial.bias_correction = bias
    box, lamp, cam = build_scene()
    d = Driver(rec, cam, keep_history_on_edit=True)
    d.frames(6)
    probe = edit(box, lamp)
    d.sync()
    vals = []
    for _ in range(12):
        d.frames(1)
        vals.append(d.pixel(probe))
    fresh = Driver(rec, cam)
    fresh.frames(12)
    expected = fresh.pixel(probe)
    print(f"\nkept history, accumulated value after 1/6/12 frames: {vals[0]:.3f} {vals[5]:.3f} "
          f"{vals[11]:.3f}; fresh session {expected:.3f}")
    assert vals[11] == pytest.approx(expected, rel=0.1)


# ---- view from the region (what view_draw sees) ------------------------------------------------------

class _FakeRegion:
    def __init__(self, width, height):
        self.width, self.height = width, height


class _FakeRV3D:
    def __init__(self, view_matrix, window_matrix, is_perspective=True):
        self.view_matrix, self.window_matrix = view_matrix, window_matrix
        self.is_perspective = is_perspective


class _FakeContext:
    def __init__(self, region, rv3d):
        self.region, self.region_data = region, rv3d


def _region_context(cam, width, height):
    dg = bpy.context.evaluated_depsgraph_get()
    ev = cam.evaluated_get(dg)
    window = ev.calc_matrix_camera(dg, x=width, y=height)
    return _FakeContext(_FakeRegion(width, height),
                        _FakeRV3D(ev.matrix_world.inverted(), window, cam.data.type != "ORTHO"))


@pytest.mark.parametrize("kind", ["persp", "persp-shift-vertical", "ortho"])
def test_view_from_region_matches_camera(scene, kind):
    cam = add_camera(location=(1, -2, 5), rotation=(0.3, 0.1, 0.7),
                     **({"type": "ORTHO", "ortho_scale": 6.0} if kind == "ortho" else {}))
    if kind == "persp-shift-vertical":
        cam.data.shift_x, cam.data.shift_y, cam.data.sensor_fit = 0.1, -0.2, "VERTICAL"
    cam.data.clip_start, cam.data.clip_end = 0.2, 50.0
    a = vp.view_from_region(_region_context(cam, 80, 60))
    b = vp.view_from_camera_object(cam, 80, 60, bpy.context.evaluated_depsgraph_get())
    assert a.perspective == b.perspective and a.size == b.size == (80, 60)
    np.testing.assert_allclose(a.matrix(), b.matrix(), atol=1e-5)
    for f in ("half_width", "half_height", "shift_x", "shift_y", "clip_start", "clip_end"):
        assert getattr(a, f) == pytest.approx(getattr(b, f), rel=1e-4, abs=1e-6), f
    half = vp.view_from_region(_region_context(cam, 80, 60), pixel_size=2)
    assert half.size == (40, 30) and half.half_width == pytest.approx(a.half_width)


def test_ortho_viewport_negative_near_plane():
    # Blender's ortho viewport clips at [-far/2, far]: the origin moves back instead.
    import mathutils
    n, f, hw, hh = -50.0, 100.0, 4.0, 3.0
    window = mathutils.Matrix(((1 / hw, 0, 0, 0), (0, 1 / hh, 0, 0),
                               (0, 0, -2 / (f - n), -(f + n) / (f - n)), (0, 0, 0, 1)))
    v = vp.view_from_matrices(mathutils.Matrix.Identity(4), window, 40, 30, False)
    assert v.clip_start == 0.0 and v.clip_end == pytest.approx(f - n)
    np.testing.assert_allclose(v.matrix()[:3, 3], (0, 0, -n))
    assert (v.half_width, v.half_height) == pytest.approx((hw, hh))


# ---- the engine layer, headless (everything but the GPU upload) -------------------------------------

class FakeEngine:
    """Stands in for the RenderEngine instance: records what view_draw asks of it."""

    def __init__(self):
        self.redraws = 0
        self.stats = []

    def tag_redraw(self):
        self.redraws += 1

    def update_stats(self, a, b):
        self.stats.append(b)

    def get_preview_pixel_size(self, scene):
        return 1


def _draw_until(eng, ctx, dg, vs, done, limit=5.0):
    """Calls view_draw like Blender's redraw loop (tag_redraw -> redraw) until done()."""
    t0 = time.perf_counter()
    calls = 0
    while time.perf_counter() - t0 < limit:
        engine_mod.RestirRenderEngine.view_draw(eng, ctx, dg)
        calls += 1
        if done():
            return calls
        time.sleep(0.002)
    raise AssertionError("view_draw did not get there in time")


def test_engine_view_update_and_draw_headless(scene, monkeypatch):
    # Full resolution whatever the machine's speed (the scale logic has its own test).
    monkeypatch.setattr(vp, "FRAME_BUDGET_MS", 1e9)
    _, lamp, cam = build_scene()
    ctx = _region_context(cam, W, H)
    eng = FakeEngine()
    dg = bpy.context.evaluated_depsgraph_get()
    # The real engine methods, unbound: they only delegate to viewport.py.
    engine_mod.RestirRenderEngine.view_update(eng, ctx, dg)
    vs = vp.session_of(eng, create=False)
    assert vs is not None and vs.error is None and vs.session is None  # nothing native yet
    vs.max_frames = 3
    _draw_until(eng, ctx, dg, vs, lambda: vs.converged)
    assert vs.error is None and vs.accumulated_frames == 3 and vs.view.size == (W, H)
    assert vs.display_size == (W, H) and vs.display_draw_size == (W, H)
    assert any(t.startswith("Pass 3/3 | 64x48") for t in eng.stats)
    redraws = eng.redraws
    engine_mod.RestirRenderEngine.view_draw(eng, ctx, dg)  # converged: no more redraw requests
    assert eng.redraws == redraws
    # Navigation (only view_draw is called): a new view, accumulation restarts, history kept.
    cam.location.x += 0.5
    ctx2 = _region_context(cam, W, H)
    _draw_until(eng, ctx2, dg, vs, lambda: vs.last_stats.get("accumulated_frames") == 1)
    assert vs.last_stats["temporal_reused"] > 0 and vs.counters["history_resets"] == 0
    # The view stops: the scene's settings return (viewport_navigation) and accumulate again.
    _draw_until(eng, ctx2, dg, vs, lambda: not vs.navigating and vs.last_stats.get("accumulated_frames") == 2)
    # A scene edit while a frame runs: synced at once, applied when the next frame starts.
    assert vs.start_frame() or vs.busy
    lamp.location.x = -2
    dg = bpy.context.evaluated_depsgraph_get()
    engine_mod.RestirRenderEngine.view_update(eng, ctx2, dg)
    assert vs.pending and vs.error is None
    _draw_until(eng, ctx2, dg, vs, lambda: vs.counters["history_resets"] == 1 and
                vs.last_stats.get("accumulated_frames") == 1)
    assert vs.last_stats["temporal_reused"] == 0  # the edit restarted the history
    # Errors never escape into Blender's draw loop; they become status text.
    engine_mod.RestirRenderEngine.view_draw(eng, _FakeContext(None, None), dg)
    assert vs.error and eng.stats[-1].startswith("RESTIR viewport: ")
    vs.free()


def test_resolution_scale_follows_the_frame_budget(scene):
    """After a change the finest scale whose estimated frame time fits the budget; an unchanged
    view is refined (scale halved) every REFINE_AFTER_FRAMES frames down to the pixel size."""
    _, _, cam = build_scene()
    vs = vp.ViewportSession()
    vs.us_per_pixel = 4.0
    assert vs.budget_scale(960, 540) == 5  # 192x108 px, 83 ms; 4 would be 240x135, 130 ms
    assert vs.budget_scale(960, 540, pixel_size=8) == 8
    dg = bpy.context.evaluated_depsgraph_get()
    vs.update(dg)
    full = vp.view_from_region(_region_context(cam, 128, 96))
    vs.us_per_pixel = 200.0  # pretend a slow machine: 128x96 needs scale 6 (22x16 px)
    assert vs.set_region_view(full) == (132, 96) and vs.view.size == (22, 16)
    scales = []
    for _ in range(3 * vp.REFINE_AFTER_FRAMES + 2):
        vs.set_region_view(full)
        scales.append(vs.scale)
        vs.render_frame()
    assert scales[0] == 6 and scales[-1] == 1 and sorted(set(scales), reverse=True) == [6, 3, 1]
    assert vs.view.size == (128, 96) and vs.counters["sessions"] == 3
    vs.set_region_view(full, pixel_size=2)
    assert vs.view.size == (64, 48)
    # Navigating keeps the scale (session and history) while the frame fits 2x the budget.
    vs.us_per_pixel = 4.0
    sessions = vs.counters["sessions"]
    vs.render_frame()
    vs.us_per_pixel = 4.0
    cam.location.x += 0.2
    moved = vp.view_from_region(_region_context(cam, 128, 96))
    vs.set_region_view(moved, pixel_size=2)
    s = vs.render_frame()
    assert vs.scale == 2 and vs.counters["sessions"] == sessions + 1  # only the pixel-size one
    assert s["temporal_reused"] > 0


@pytest.mark.parametrize("scale", [1, 3, 5])
def test_scaled_view_covers_the_region_exactly(scene, scale):
    cam = add_camera(location=(1, -2, 5), rotation=(0.3, 0.1, 0.7), shift_x=0.05)
    full = vp.view_from_region(_region_context(cam, 101, 67))
    sv, dw, dh = vp.scaled_view(full, scale)
    assert (dw, dh) == (-(-101 // scale) * scale, -(-67 // scale) * scale)
    for p in [(0, 0, 0), (1, 1, 0.5), (-1, 0.3, 1)]:
        fx, fy = project(full, p)
        sx, sy = project(sv, p)
        assert (sx * scale, sy * scale) == pytest.approx((fx, fy), abs=1e-6)


def test_gpu_is_unavailable_headless_and_draw_is_guarded():
    assert bpy.app.background
    import gpu
    with pytest.raises(SystemError):
        gpu.types.Buffer("FLOAT", 4, [0.0] * 4)
    # The guarded upload returns before touching gpu.
    vp._draw_texture(None, None, None, np.zeros(4, np.float32), 1, 1, 1, 1)


def test_render_frame_keeps_main_thread_denormals(scene, rec):
    # The native frame sets FTZ/DAZ on its calling thread; view_draw runs on Blender's main
    # thread, so ViewportSession renders on a worker thread.
    def denormals_kept():
        return bool(np.array([1e-39], np.float32)[0] * np.float32(1.0) != 0)

    assert denormals_kept()
    _, _, cam = build_scene()
    d = Driver(rec, cam)
    d.frames(2)
    assert denormals_kept()


def test_display_pixels_clamps_for_half_float():
    a = np.array([np.nan, np.inf, -np.inf, 1e6, -1.0, 0.5, 65504.0, 70000.0], np.float32)
    vp.display_pixels(a)
    np.testing.assert_array_equal(a, [0, 65504, 0, 65504, 0, 0.5, 65504, 65504])


# ---- cost of an incremental update ---------------------------------------------------------------------

def test_incremental_update_cost(scene, rec, count_mesh_exports):
    """Rebuilding the native Scene from cached data vs. exporting: measured, printed."""
    import time
    _, lamp, cam = build_scene()
    grid = bpy.data.meshes.new("Grid")
    n = 160  # 2 x 159^2 = 50.6k triangles
    xs = np.linspace(-4, 4, n)
    verts = [(x, y, 0.3 + 0.1 * math.sin(3 * x) * math.cos(2 * y)) for y in xs for x in xs]
    faces = [(j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i)
             for j in range(n - 1) for i in range(n - 1)]
    grid.from_pydata(verts, [], faces)
    grid.update()
    ob = bpy.data.objects.new("Grid", grid)
    ob.location.z = -0.35
    bpy.context.scene.collection.objects.link(ob)
    t0 = time.perf_counter()
    d = Driver(rec, cam)
    full_sync = (time.perf_counter() - t0) * 1e3
    d.frames(1)
    first_build = d.vs.timings["ms_build"]
    count_mesh_exports.clear()
    lamp.location.x = 1.5
    t0 = time.perf_counter()
    d.sync()
    incr = (time.perf_counter() - t0) * 1e3
    d.frames(1)
    build = d.vs.timings["ms_build"]
    print(f"\n{d.vs._scene_data.num_triangles} triangles: first sync (full export) {full_sync:.1f} ms, "
          f"light-move sync {incr:.1f} ms (of which depsgraph walk {d.vs.timings['ms_sync']:.1f}), "
          f"native scene rebuild {build:.1f} ms (first {first_build:.1f} ms)")
    assert count_mesh_exports == []
    assert incr < full_sync
