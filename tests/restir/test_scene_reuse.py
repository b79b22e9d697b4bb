"""The viewport's fast paths in the core (issue: viewport without rebuilds): the session's own
camera (RestirSession.set_camera) and Scenes built from a previous Scene's meshes, textures and
world map (Scene.add_mesh_handle, add_texture_handle, share_world_map_of). Each must give the
image the slow path gives, bit for bit: the same maths, without the copies and BVH builds."""

import gc

import numpy as np
import pytest

import _restir_native as rn
import rt_scenes as S

W, H = 40, 28
F32 = np.float32


def _params(**kw):
    P = S.restir_params(**kw)
    P.frame.threads = 2
    return P


def _frames(sess, n):
    out = np.empty(W * H * 4, dtype=F32)
    imgs = []
    for _ in range(n):
        sess.render_frame()
        sess.read_frame(out)
        imgs.append(out.copy())
    return imgs


def _translate(x, y=0.0, z=0.0):
    m = np.eye(4, dtype=F32)
    m[:3, 3] = (x, y, z)
    return m


def _textured_scene(box_x=0.0, lamp_power=6.0, prev=None, camera=True, world_map=None):
    """Ground (image-textured), a box, an emissive cloud, a point light, optionally a world map.
    prev: a committed Scene built by this function whose meshes / texture / world map are reused."""
    s = rn.Scene()
    rng = np.random.default_rng(5)
    texels = (rng.random(16 * 16 * 4) * 255).astype(np.uint8)
    if prev is None:
        tex = s.add_texture_u8(16, 16, texels, True)
    else:
        tex = s.add_texture_handle(prev.texture_handle(0))
    ground = rn.Material()
    ground.kind = rn.MaterialKind.DIFFUSE
    ground.base_color = (0.6, 0.6, 0.6)
    ref = rn.TextureRef()
    ref.texture = tex
    ground.base_color_tex = ref
    g_id = s.add_material(ground)
    box = rn.Material()
    box.kind = rn.MaterialKind.DIFFUSE
    box.base_color = (0.7, 0.35, 0.25)
    b_id = s.add_material(box)
    em = rn.Material()
    em.kind = rn.MaterialKind.EMISSION
    em.emission = (2.0, 1.6, 1.2)
    e_id = s.add_material(em)
    if prev is None:
        gv = np.array([[-6, -6, 0], [6, -6, 0], [6, 6, 0], [-6, 6, 0]], dtype=F32)
        gt = np.array([[0, 1, 2], [0, 2, 3], [0, 0, 0]], dtype=np.int32)  # one degenerate triangle
        guv = np.array([[0, 0], [3, 0], [3, 3], [0, 0], [3, 3], [0, 3], [0, 0], [0, 0], [0, 0]], dtype=F32)
        m_ground = s.add_mesh(gv, gt, None, guv, None)
        bv = np.array([[-.35, -.3, 0], [.35, -.3, 0], [.35, .3, 0], [-.35, .3, 0],
                       [-.35, -.3, .9], [.35, -.3, .9], [.35, .3, .9], [-.35, .3, .9]], dtype=F32)
        bt = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                       [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], dtype=np.int32)
        m_box = s.add_mesh(bv, bt, None, None, None)
        pos, idx, _ = S.emissive_cloud(60, size=0.15)
        m_cloud = s.add_mesh(pos, idx, None, None, None)
    else:
        m_ground, m_box, m_cloud = (s.add_mesh_handle(prev.mesh_handle(i)) for i in range(3))
    s.add_instance(m_ground, np.eye(4, dtype=F32), np.array([g_id], dtype=np.int32), 1)
    s.add_instance(m_box, _translate(box_x), np.array([b_id], dtype=np.int32), 2)
    s.add_instance(m_cloud, np.eye(4, dtype=F32), np.array([e_id], dtype=np.int32), 3)
    lamp = rn.Light()
    lamp.type = rn.LightType.POINT
    lamp.position = (-1.2, 0.5, 1.4)
    lamp.radius = 0.1
    lamp.emission = (lamp_power,) * 3
    lamp.key = 101
    s.add_light(lamp)
    s.set_world((0.05, 0.05, 0.06))
    if world_map is not None:
        if prev is None:
            s.set_world_map(world_map)
        else:
            s.share_world_map_of(prev)
    if camera:
        s.set_camera(S.make_camera(width=W, height=H))
    report = s.commit()
    return s, report


def test_shared_meshes_render_as_fresh_ones_and_keep_their_report():
    env = np.random.default_rng(1).random((8, 16, 3)).astype(F32)
    first, _ = _textured_scene(world_map=env)
    moved_fresh, rep_fresh = _textured_scene(box_x=0.6, lamp_power=9.0, world_map=env)
    moved_shared, rep_shared = _textured_scene(box_x=0.6, lamp_power=9.0, prev=first, world_map=env)
    assert rep_fresh["dropped_degenerate"] == rep_shared["dropped_degenerate"] == 1
    assert rep_fresh["triangles"] == rep_shared["triangles"]
    assert rep_fresh["texture_bytes"] == rep_shared["texture_bytes"] > 0
    assert rep_fresh["world_map_bytes"] == rep_shared["world_map_bytes"] > 0
    assert moved_fresh.world_map_info["hash"] == moved_shared.world_map_info["hash"]
    del first
    gc.collect()  # the shared meshes, texture and map outlive the Scene that built them
    for mode in ("RESTIR", "REFERENCE"):
        a = _frames(_session(moved_fresh, mode), 3)
        b = _frames(_session(moved_shared, mode), 3)
        for fa, fb in zip(a, b):
            assert np.isfinite(fa).all()
            np.testing.assert_array_equal(fa, fb)
    # And the box really moved: the image differs from the unmoved scene's.
    still, _ = _textured_scene(world_map=env)
    assert not np.array_equal(_frames(_session(still, "REFERENCE"), 1)[0],
                              _frames(_session(moved_shared, "REFERENCE"), 1)[0])


def _session(scene, mode="RESTIR"):
    sess = rn.RestirSession(W, H, _params(mode=mode))
    sess.set_scene(scene)
    return sess


def test_handles_need_a_committed_scene():
    s = rn.Scene()
    s.add_mesh(np.zeros((3, 3), F32), np.array([[0, 1, 2]], np.int32))
    with pytest.raises(Exception, match="commit"):
        s.mesh_handle(0)
    s.commit()
    with pytest.raises(Exception):
        s.mesh_handle(1)
    h = s.mesh_handle(0)
    assert h.triangles == 1
    t = rn.Scene()
    t.add_mesh_handle(h)
    t.commit()
    with pytest.raises(Exception, match="committed"):
        t.add_mesh_handle(h)


def test_session_camera_equals_a_scene_camera_and_keeps_history():
    near = S.make_camera(eye=(0.3, -3.0, 4.4), width=W, height=H)
    moved = S.make_camera(eye=(0.8, -2.6, 4.2), width=W, height=H)
    scene_a = S.build_scene(width=W, height=H, camera=near)
    scene_b = S.build_scene(width=W, height=H, camera=moved)
    # Slow path: a new Scene with the moved camera.
    slow = rn.RestirSession(W, H, _params())
    slow.set_scene(scene_a)
    _frames(slow, 3)
    slow.set_scene(scene_b)
    slow_imgs = _frames(slow, 3)
    # Fast path: the same Scene, the session's camera moved.
    fast = rn.RestirSession(W, H, _params())
    fast.set_scene(scene_a)
    _frames(fast, 3)
    fast.set_camera(moved)
    fast_imgs = []
    for _ in range(3):
        st = fast.render_frame()
        out = np.empty(W * H * 4, F32)
        fast.read_frame(out)
        fast_imgs.append(out)
        assert st["temporal_reused"] > 0.5 * W * H  # history reprojected, not reset
    for a, b in zip(slow_imgs, fast_imgs):
        np.testing.assert_array_equal(a, b)
    # A fresh session on the moved view: the same surfaces (the camera really changed).
    fresh = _frames(_session(scene_b), 1)[0]
    stale = _frames(_session(scene_a), 1)[0]
    mine = fast_imgs[0]
    assert np.abs(mine - fresh).mean() < 0.5 * np.abs(stale - fresh).mean()


def test_session_camera_survives_a_scene_without_one_and_validates():
    scene = S.build_scene(width=W, height=H)
    bare, _ = _textured_scene(camera=False)
    sess = rn.RestirSession(W, H, _params())
    with pytest.raises(Exception, match="camera"):
        sess.set_scene(bare)  # no camera anywhere yet
    sess.set_camera(S.make_camera(width=W, height=H))
    sess.set_scene(bare)
    img = _frames(sess, 2)[-1]
    assert np.isfinite(img).all() and img.max() > 0
    bad = S.make_camera(width=W, height=H)
    m = np.eye(4, dtype=F32)
    m[0, 0] = np.nan
    bad.world_from_camera = m
    with pytest.raises(ValueError, match="non-finite"):
        sess.set_camera(bad)
    # A scene with a camera replaces the session's (the F12 path sets the camera on the Scene):
    # in Reference mode (no history) the image is then exactly a fresh session's.
    ref = rn.RestirSession(W, H, _params(mode="REFERENCE"))
    ref.set_camera(S.make_camera(eye=(2.0, -2.0, 3.0), width=W, height=H))
    ref.set_scene(scene)
    np.testing.assert_array_equal(_frames(ref, 1)[0], _frames(_session(scene, "REFERENCE"), 1)[0])
