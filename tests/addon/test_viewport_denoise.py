# Viewport denoising (scene.restir.use_viewport_denoising): Blender's own OpenImageDenoise called
# through its C API (restir_addon/oidn.py) on the viewport's accumulated image, headless through
# the ViewportSession (docs/viewport.md, Denoising).
import os

import bpy
import numpy as np
import pytest

from restir_addon import oidn
from restir_test_helpers import requires_native
from test_viewport import Driver, build_scene, rec  # noqa: F401 - rec is a fixture

W, H = 64, 48


def _mapped_oidn_files():
    with open("/proc/self/maps") as f:
        return {line.split()[-1] for line in f if "OpenImageDenoise" in line}


def test_the_library_is_blenders_own():
    # Linux only, as the extension's wheel (/proc/self/maps).
    assert oidn.available(), oidn.load_error()
    d = oidn.Denoiser()
    assert d.version >= 20000  # OIDN 2.x (Blender 5.0 ships 2.3.3)
    # One OIDN in the process, from Blender's own library directory (the one with its Embree).
    files = _mapped_oidn_files()
    dirs = {os.path.dirname(os.path.realpath(f)) for f in files}
    assert len(dirs) == 1, files
    assert any(n.startswith("libembree4.so") for n in os.listdir(dirs.pop())), files
    d.close()


def _smooth(width, height):
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    rgb = np.stack([0.2 + 0.6 * x / width, 0.3 + 0.4 * y / height,
                    0.5 + 0.3 * np.sin(x / 9.0)], axis=-1)
    return rgb.reshape(-1, 3)


def test_denoiser_removes_noise_and_keeps_alpha():
    rng = np.random.default_rng(1)
    clean = _smooth(W, H)
    rgba = np.empty((W * H, 4), np.float32)
    rgba[:, :3] = np.maximum(clean * rng.exponential(1.0, clean.shape), 0)  # unbiased noise
    rgba[:, 3] = np.where(np.arange(W * H) % 7 == 0, 0.5, 1.0)
    albedo = np.full((W * H, 3), 0.8, np.float32)
    normal = np.tile(np.float32([0, 0, 1]), (W * H, 1))
    d = oidn.Denoiser()
    out = d.denoise(rgba.reshape(-1), albedo, normal, W, H).reshape(-1, 4)
    e_raw = np.sqrt(np.mean((rgba[:, :3] - clean) ** 2))
    e_den = np.sqrt(np.mean((out[:, :3] - clean) ** 2))
    assert e_den < 0.3 * e_raw, (e_raw, e_den)
    np.testing.assert_array_equal(out[:, 3], rgba[:, 3])
    assert out[:, :3].mean() == pytest.approx(rgba[:, :3].mean(), rel=0.05)
    # Bad input: NaN / Inf are zeroed before OIDN sees them, the output is finite.
    bad = rgba.copy()
    bad[::5, 0] = np.nan
    bad[::11, 1] = np.inf
    assert np.isfinite(d.denoise(bad.reshape(-1), albedo, normal, W, H)).all()
    # Tiny images come back unchanged; a wrong size is an error, not a crash.
    tiny = rgba[:16].reshape(-1)
    np.testing.assert_array_equal(d.denoise(tiny, albedo[:16], normal[:16], 4, 4), tiny)
    with pytest.raises(ValueError):
        d.denoise(rgba.reshape(-1), albedo, normal, W + 1, H)
    d.close()


def _raw(driver):
    s = driver.vs.session
    buf = np.zeros(s.width * s.height * 4, np.float32)
    s.read_accumulated(buf)
    return buf.reshape(s.height, s.width, 4)


def _rmse(a, b):
    return float(np.sqrt(np.mean((a[..., :3] - b[..., :3]) ** 2)))


@requires_native
def test_viewport_denoises_from_the_start_pass(scene, rec):  # noqa: F811
    _, _, cam = build_scene()
    s = scene.restir
    # Converged reference first (no denoising): 96 passes. Its edges are anti-aliased by 96
    # jittered passes, which 2 passes are not, denoised or not; the noise the denoiser is for
    # shows on the surfaces away from edges (about half the image).
    ref_driver = Driver(rec, cam)
    ref_driver.frames(96)
    ref = ref_driver.image()
    gy, gx = np.gradient(ref[..., :3].mean(-1))
    flat = np.hypot(gx, gy) < 0.02
    assert 0.3 < flat.mean() < 0.8
    s.use_viewport_denoising = True
    s.viewport_denoising_start_frame = 2
    d = Driver(rec, cam)
    st = d.frames(1)[0]
    assert not st["denoised"]
    np.testing.assert_array_equal(d.image(), _raw(d))   # before the start pass: the raw image
    us_before = d.vs.us_per_pixel
    st = d.frames(1)[0]
    assert st["denoised"] and st["accumulated_frames"] == 2
    # The denoiser's time counts in the resolution-scale estimate (docs/viewport.md, section 4).
    ms = st["ms_total"] + d.vs.timings["ms_denoise"]
    expected = 1e3 * ms / (W * H) if us_before is None else 0.5 * (us_before + 1e3 * ms / (W * H))
    assert d.vs.us_per_pixel == pytest.approx(expected, rel=1e-6)
    assert d.vs.counters["denoised_frames"] == 1 and d.vs.timings["ms_denoise"] > 0
    img, raw = d.image(), _raw(d)
    assert np.isfinite(img).all() and img.shape == (H, W, 4)
    np.testing.assert_array_equal(img[..., 3], raw[..., 3])
    e_raw, e_den = _rmse(raw[flat], ref[flat]), _rmse(img[flat], ref[flat])
    # Reported in docs/viewport.md (Denoising): about 0.55x on 3 seeds.
    print(f"\nVIEWPORT DENOISE {W}x{H}, 2 passes vs 96, surfaces away from edges: RMSE raw "
          f"{e_raw:.4f}, denoised {e_den:.4f}; whole image raw {_rmse(raw, ref):.4f}, denoised "
          f"{_rmse(img, ref):.4f}; OIDN {d.vs.timings['ms_denoise']:.1f} ms, pass "
          f"{st['ms_total']:.1f} ms")
    assert e_den < 0.75 * e_raw
    assert _rmse(img, ref) < _rmse(raw, ref)
    assert img[..., :3].mean() == pytest.approx(raw[..., :3].mean(), rel=0.03)
    # Switching it off restarts the accumulation and shows the raw image again.
    s.use_viewport_denoising = False
    assert d.sync()
    st = d.frames(1)[0]
    assert st["accumulated_frames"] == 1 and not st["denoised"]
    np.testing.assert_array_equal(d.image(), _raw(d))


@requires_native
def test_a_denoiser_failure_shows_the_raw_image(scene, rec, monkeypatch):  # noqa: F811
    _, _, cam = build_scene()
    scene.restir.use_viewport_denoising = True

    def broken():
        raise oidn.OidnError("no OIDN here")

    monkeypatch.setattr(oidn, "Denoiser", broken)
    d = Driver(rec, cam)
    st = d.frames(1)[0]
    assert not st["denoised"] and "no OIDN here" in d.vs.denoise_error
    np.testing.assert_array_equal(d.image(), _raw(d))


class _FakeSession:
    def __init__(self, albedo, normal):
        self.albedo, self.normal = albedo, normal

    def read_albedo(self, out):
        out[:] = self.albedo

    def read_normal(self, out):
        out[:] = self.normal


def test_denoising_data_average():
    # The viewport's guides: the mean over the accumulated passes, restarted by reset().
    from restir_addon.utils import DenoisingDataAverage
    avg = DenoisingDataAverage(2)
    a = np.zeros(6, np.float32)
    for albedo in (0.2, 1.0, 0.6):   # an edge pixel seen on either side of the jitter
        avg.add(_FakeSession(np.full(6, albedo, np.float32), np.tile([0, 0, 1], 2)))
    np.testing.assert_allclose(avg.read_albedo(a), 0.6, rtol=1e-6)
    np.testing.assert_allclose(avg.read_normal(np.zeros(6, np.float32)), np.tile([0, 0, 1], 2))
    avg.reset()
    avg.add(_FakeSession(np.full(6, np.nan, np.float32), np.zeros(6, np.float32)))
    assert avg.count == 1 and np.isfinite(avg.read_albedo(a)).all()


@requires_native
def test_engine_view_draw_shows_denoised(scene, monkeypatch):
    # Through the engine's view_update / view_draw (fake engine and region, as test_viewport.py):
    # the status line says Denoised once the start pass is reached.
    from restir_addon import engine as engine_mod
    from restir_addon import viewport as vp
    from test_viewport import FakeEngine, _draw_until, _region_context
    monkeypatch.setattr(vp, "FRAME_BUDGET_MS", 1e9)
    _, _, cam = build_scene()
    scene.restir.use_viewport_denoising = True
    scene.restir.viewport_denoising_start_frame = 2
    ctx = _region_context(cam, W, H)
    eng = FakeEngine()
    dg = bpy.context.evaluated_depsgraph_get()
    engine_mod.RestirRenderEngine.view_update(eng, ctx, dg)
    vs = vp.session_of(eng, create=False)
    vs.max_frames = 3
    _draw_until(eng, ctx, dg, vs, lambda: vs.converged)
    assert vs.error is None and vs.denoise_error is None
    passes = [t for t in eng.stats if t.startswith("Pass ")]
    assert passes[0].startswith("Pass 1/3") and "Denoised" not in passes[0]
    assert passes[-1].startswith("Pass 3/3") and passes[-1].endswith("| Denoised")
    assert vs.counters["denoised_frames"] == 2
    vs.free()
