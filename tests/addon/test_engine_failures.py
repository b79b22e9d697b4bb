# Failure paths of the engine, each in a fresh interpreter: a segfault (bpy 5.0.1 crashes when
# a render ends without a result while write_still=True) must fail one test, not the session.
import textwrap

import pytest

from restir_test_helpers import requires_native, run_subprocess

SCENE = textwrap.dedent("""
    import os, tempfile
    os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp())
    import bpy, numpy as np
    import restir_addon
    from restir_test_helpers import *
    restir_addon.register()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    black_world()
    add_plane(material=diffuse_material())
    add_light(kind="SUN", energy=1.0)
    add_camera(location=(0, 0, 1), ortho_scale=0.05)
    OUT = os.path.join(tempfile.mkdtemp(), "out.exr")
    setup_render(sc, 16, 16, samples=4, path=OUT)
""")


def _run(body, timeout=120):
    proc = run_subprocess(SCENE + textwrap.dedent(body), timeout=timeout)
    tail = f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    assert proc.returncode == 0, f"exit {proc.returncode}\n{tail}"
    return proc.stdout + proc.stderr


@requires_native
@pytest.mark.parametrize("animation", [False, True], ids=["still", "animation"])
def test_exception_in_render_becomes_operator_error(animation):
    out = _run(f"""
        import restir_addon.engine as eng
        def boom(*a, **k):
            raise ValueError("injected failure")
        eng.export_scene = boom
        sc.frame_start, sc.frame_end = 1, 2
        sc.render.filepath = OUT.replace("out.exr", "f_####")
        try:
            if {animation}:
                bpy.ops.render.render(animation=True)
            else:
                bpy.ops.render.render(write_still=True)
        except RuntimeError as e:
            print("RAISED:", e)
        else:
            print("NO ERROR")
    """)
    assert "RAISED:" in out and "injected failure" in out, out


def test_missing_native_module_is_a_clear_error():
    # A blocked import behaves exactly like a missing build (no stand-in module is used).
    proc = run_subprocess(textwrap.dedent("""
        import sys
        sys.modules["_restir_native"] = None   # makes `import _restir_native` fail
    """) + SCENE + textwrap.dedent("""
        try:
            bpy.ops.render.render(write_still=True)
        except RuntimeError as e:
            print("RAISED:", e)
    """))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "RAISED:" in proc.stdout and "_restir_native" in proc.stdout, proc.stdout


@requires_native
def test_cancel_during_sampling_keeps_a_valid_image():
    out = _run("""
        import restir_addon.engine as eng, restir_addon.native as nat
        made = []
        real = nat.reference_renderer
        def keep(*a, **k):
            made.append(real(*a, **k))
            return made[-1]
        nat.reference_renderer = keep
        calls = [0]
        def cancel_requested(self):
            calls[0] += 1
            return calls[0] >= 2
        eng.RestirRenderEngine._cancel_requested = cancel_requested
        eng.TARGET_CALL_SECONDS = 1e-9      # one tile per call, so a cancel lands mid-frame
        setup_render(sc, 96, 64, samples=500, path=OUT)
        sc.restir.render_mode = "REFERENCE"  # the tiled progressive integrator
        bpy.ops.render.render(write_still=True)
        px = read_exr(OUT)["RGBA"]
        print("FINITE", bool(np.isfinite(px).all()), "SHAPE", px.shape,
              "DONE", made[0].samples_done, "CALLS", calls[0])
        lit = px[..., 0][px[..., 0] > 0]
        print("LIT", lit.size, "OF", px[..., 0].size)
        made.clear()  # no native objects alive at interpreter exit
    """)
    assert "FINITE True" in out and "SHAPE (64, 96, 4)" in out, out
    # Cancelled after the second one-tile call: most tiles never got a sample, and no pixel
    # finished all 500 samples, yet the image is valid and the render is not an error.
    assert "DONE 0" in out and "CALLS 2" in out, out
    assert "nanobind: leaked" not in out


@requires_native
def test_cancel_mid_frame_restir_keeps_a_valid_image_and_returns_quickly():
    # ReSTIR mode runs each frame on a worker thread and polls test_break every 50 ms: Esc during
    # the third frame must stop that frame (not wait for it), keep the two finished frames and
    # write a valid image.
    out = _run("""
        import time
        import restir_addon.engine as eng, restir_addon.native as nat
        made, t_cancel, starts, durations = [], [], [], []
        real_session = nat.restir_session
        def keep(*a, **k):
            made.append(real_session(*a, **k))
            return made[-1]
        nat.restir_session = keep
        def cancel_requested(self):
            # Polled only while a frame runs: the first poll of the third frame is ~50 ms in.
            if len(starts) >= 3:
                t_cancel.append(time.perf_counter())
                return True
            return False
        eng.RestirRenderEngine._cancel_requested = cancel_requested
        real_run = eng.RestirRenderEngine._run_cancellable
        def timed(self, session):
            t0 = time.perf_counter()
            starts.append(t0)
            try:
                return real_run(self, session)
            finally:
                durations.append(time.perf_counter() - t0)
        eng.RestirRenderEngine._run_cancellable = timed
        texts = []
        real_stats = eng.RestirRenderEngine._stats
        def stats(self, text, force=False):
            texts.append(text)
            real_stats(self, text, force)
        eng.RestirRenderEngine._stats = stats
        setup_render(sc, 400, 300, samples=4, path=OUT)
        s = sc.restir
        s.render_mode, s.frames, s.warmup_frames = "RESTIR", 1000, 0
        # Heavier frames (more candidates and neighbours) so that a frame spans several polls.
        s.initial.num_infinite_light_samples = 32
        s.spatial.num_samples = 8
        s.spatial.bias_correction = "RAY_TRACED"
        bpy.ops.render.render(write_still=True)
        t_end = time.perf_counter()
        px = read_exr(OUT)["RGBA"]
        full, last = durations[0], durations[-1]
        print("FINITE", bool(np.isfinite(px).all()), "SHAPE", px.shape, "MEAN", float(px[..., 0].mean()))
        print("FRAMES", made[0].accumulated_frames, "RUNS", len(durations))
        print("FULL_FRAME_S %.3f CANCELLED_FRAME_S %.3f" % (full, last))
        print("ESC_TO_IMAGE_WRITTEN_S %.3f" % (t_end - t_cancel[0]))
        print("LAST", texts[-1])
        made.clear()
    """)
    assert "FINITE True" in out and "SHAPE (300, 400, 4)" in out, out
    # Exactly the two finished frames were averaged; the cancelled third frame was dropped.
    assert "FRAMES 2 RUNS 3" in out, out
    assert "Cancelled, 2/1000 passes" in out, out
    mean = float(out.split("MEAN")[1].split()[0])
    assert abs(mean - 1 / 3.141592653589793) < 0.01, out
    full = float(out.split("FULL_FRAME_S")[1].split()[0])
    cancelled = float(out.split("CANCELLED_FRAME_S")[1].split()[0])
    # The cancelled frame returned well before a full frame's time (poll 50 ms + native exit).
    assert full > 0.2, out
    assert cancelled < 0.6 * full, out
    assert float(out.split("ESC_TO_IMAGE_WRITTEN_S")[1].split()[0]) < 1.0, out
    assert "nanobind: leaked" not in out


@requires_native
def test_no_camera_reports_error_without_crash():
    out = _run("""
        bpy.data.objects.remove(sc.camera)
        try:
            bpy.ops.render.render(write_still=True)
        except RuntimeError as e:
            print("RAISED:", e)
    """)
    assert "RAISED:" in out and "camera" in out.lower(), out
