# RESTIR test harness: render a bpy scene with Cycles (or any engine id) and read it back as numpy.
"""Render the current bpy scene and return float32 numpy arrays.

    from tests.harness.cycles import render_cycles, render_engine
    out = render_cycles(scene, samples=64, seed=1)     # {"Combined": (H, W, 4) float32}
    out.seconds                                        # wall time of bpy.ops.render.render
    out = render_engine(scene, "RESTIR", samples=64, seed=1)

Arrays are in Blender's render-rect order: row 0 is the BOTTOM row of the image.

How the image gets out (measured, bpy 5.0.1, see docs/testing.md):
- ``bpy.ops.render.render(write_still=True)`` to a 32-bit float EXR (RGBA, or multilayer when
  extra passes are requested), read with OpenEXR. EXR row 0 is the TOP row, so it is flipped.
  The Render Result image cannot be read in background mode (its ``pixels`` are empty), and
  ``image.save_render`` would just be a second way to write the same file.
- EXR is written in scene-linear regardless of the view transform (checked: world colour 0.3 is
  0.3 in the file under AgX as well as under Standard).

Persistent-data gotcha (docs/testing.md, section 1): with
``render.use_persistent_data = True`` Cycles silently re-renders with the *previous* sample count.
We force ``use_persistent_data = False`` (unless asked) AND touch an RNA property with an update
callback plus update the depsgraph before every render, so changed settings are always picked up.
``tests/render/test_harness_selfcheck.py::test_samples_are_honoured`` guards this.
"""

from __future__ import annotations

import os
import tempfile
import time
from contextlib import contextmanager

import numpy as np

try:
    import bpy
except ImportError:  # pragma: no cover
    bpy = None


class RenderOutput(dict):
    """dict of pass name -> float32 array (H, W, C), plus render metadata."""

    seconds: float = 0.0
    engine: str = ""
    samples: int = 0
    seed: int = 0


# --------------------------------------------------------------------------------------------
# Engine adapters: how to set samples/seed (and comparison settings) for each engine id.
# --------------------------------------------------------------------------------------------

def configure_cycles(scene, samples, seed, light_tree=True, threads=None):
    """Cycles settings for direct-lighting comparisons. Everything not listed is left to the
    scene (pixel filter, film transparency, resolution, camera)."""
    c = scene.cycles
    c.device = "CPU"
    c.samples = int(samples)
    c.seed = int(seed)
    c.use_animated_seed = False
    c.sample_offset = 0
    c.use_adaptive_sampling = False
    c.time_limit = 0.0
    c.use_denoising = False
    c.use_preview_denoising = False
    # Direct lighting only: camera ray -> first hit -> NEE (+ MIS'd BSDF sample), visible emission.
    c.max_bounces = 0
    c.diffuse_bounces = 0
    c.glossy_bounces = 0
    c.transmission_bounces = 0
    c.volume_bounces = 0
    # Alpha-tested scenes (tests/scenes: the "cycles_transparent_bounces" property) let camera and
    # shadow rays pass transparent surfaces, as RESTIR's stochastic alpha does; 0 makes them opaque.
    c.transparent_max_bounces = int(scene.get("cycles_transparent_bounces", 0))
    c.caustics_reflective = False
    c.caustics_refractive = False
    c.blur_glossy = 0.0
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = 0.0
    c.use_light_tree = bool(light_tree)
    c.light_sampling_threshold = 0.0  # no probabilistic light termination (extra noise)
    c.use_guiding = False
    c.min_light_bounces = 0
    c.min_transparent_bounces = 0
    if hasattr(c, "use_auto_tile"):
        c.use_auto_tile = False
    if threads is not None:
        scene.render.threads_mode = "FIXED"
        scene.render.threads = int(threads)


def set_restir_setting(scene, dotted, value):
    """scene.restir.<dotted> = value ("frames", "temporal.bias_correction"); a missing property
    raises instead of being ignored, so a renamed setting cannot silently leave a default."""
    obj = scene.restir
    *groups, name = dotted.split(".")
    for g in groups:
        obj = getattr(obj, g)
    if name not in obj.bl_rna.properties:
        raise AttributeError(f"scene.restir.{dotted} does not exist")
    setattr(obj, name, value)
    if getattr(obj, name) != value and not isinstance(value, float):
        raise ValueError(f"scene.restir.{dotted} = {value!r} did not stick ({getattr(obj, name)!r})")


def configure_restir(scene, samples, seed, mode="REFERENCE", threads=None, settings=None, **_ignored):
    """RESTIR add-on adapter: settings live in scene.restir (samples, seed, render_mode, and
    any other scene.restir property by dotted name in `settings`)."""
    s = scene.restir
    s.samples = int(samples)
    s.seed = int(seed)
    if mode is not None and hasattr(s, "render_mode"):
        s.render_mode = mode
    if threads is not None and hasattr(s, "threads"):
        s.threads = int(threads)
    for k, v in (settings or {}).items():
        set_restir_setting(scene, k, v)


ENGINE_ADAPTERS = {
    "CYCLES": configure_cycles,
    "RESTIR": configure_restir,
}


def engine_available(engine_id):
    if bpy is None:
        return False
    items = bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items
    if engine_id in items.keys():
        return True
    # Python engines are added dynamically; enum_items of the class may lag behind.
    subclasses = bpy.types.RenderEngine.__subclasses__()
    return engine_id in {getattr(e, "bl_idname", None) for e in subclasses}


# --------------------------------------------------------------------------------------------
# Output settings and EXR read-back
# --------------------------------------------------------------------------------------------

def _configure_output(scene, path, multilayer):
    ims = scene.render.image_settings
    if hasattr(ims, "media_type"):  # Blender >= 5.0
        ims.media_type = "MULTI_LAYER_IMAGE" if multilayer else "IMAGE"
    ims.file_format = "OPEN_EXR_MULTILAYER" if multilayer else "OPEN_EXR"
    if not multilayer:
        ims.color_mode = "RGBA"
    ims.color_depth = "32"
    ims.exr_codec = "ZIP"
    scene.render.filepath = path
    scene.render.use_file_extension = False
    scene.render.use_overwrite = True
    scene.render.use_placeholder = False
    scene.render.use_compositing = False
    scene.render.use_sequencer = False
    scene.render.use_stamp = False
    # PNG previews should be plain sRGB; EXR stays linear either way.
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"


def read_exr(path, flip=True):
    """Read an EXR written by Blender into {pass: (H, W, C) float32}, row 0 = bottom.

    Handles single-part RGBA files ("RGBA" -> "Combined") and Blender 5.0 multilayer files,
    which are MULTI-PART: one part per pass ("ViewLayer.Combined", "ViewLayer.Depth" with
    channel "ViewLayer.Depth.Z", ...). OpenEXR.File.channels() only returns part 0, so iterate
    the parts. Component channels are ordered R,G,B,A / X,Y,Z / U,V,A as Blender writes them.
    """
    import OpenEXR

    order = {c: i for i, c in enumerate("RGBAXYZUVW")}
    groups = {}
    with OpenEXR.File(path, separate_channels=False) as f:
        for part in f.parts:
            for name, ch in part.channels.items():
                px = np.asarray(ch.pixels, dtype=np.float32)
                if px.ndim == 3:  # grouped RGB(A) channel
                    groups.setdefault(name, {})[""] = px
                    continue
                base, _, comp = name.rpartition(".")
                if not base or len(comp) != 1:
                    base, comp = name, ""
                groups.setdefault(base, {})[comp] = px[:, :, None] if px.ndim == 2 else px
    res = {}
    for base, comps in groups.items():
        if "" in comps and len(comps) == 1:
            px = comps[""]
        else:
            keys = sorted(comps, key=lambda c: order.get(c, 99))
            px = np.concatenate([comps[k] for k in keys], axis=2)
        key = base.split(".", 1)[1] if "." in base else base
        if key in ("RGBA", "RGB", ""):
            key = "Combined"
        res[key] = np.ascontiguousarray(px[::-1] if flip else px)
    return res


@contextmanager
def _tempdir(keep_dir=None):
    if keep_dir:
        os.makedirs(keep_dir, exist_ok=True)
        yield keep_dir
    else:
        with tempfile.TemporaryDirectory(prefix="restir_render_") as d:
            yield d


def _force_sync(scene):
    """Work around the persistent-data stale-settings bug (docs/testing.md, section 1)."""
    r = scene.render
    r.resolution_percentage = r.resolution_percentage  # RNA update callback -> tag for re-sync
    bpy.context.view_layer.update()
    bpy.context.evaluated_depsgraph_get().update()


# --------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------

def render_engine(scene, engine_id, samples, seed, passes=("Combined",), persistent_data=False,
                  keep_dir=None, **engine_options):
    """Render `scene` with `engine_id` and return a RenderOutput {pass: float32 (H, W, C)}.

    passes: "Combined" always; "Depth" (Z) optional (switches to multilayer EXR).
    engine_options go to the engine adapter (Cycles: light_tree=True, threads=None).
    """
    if bpy is None:
        raise RuntimeError("bpy is not available")
    if not engine_available(engine_id):
        raise RuntimeError(f"render engine {engine_id!r} is not registered")
    scene.render.engine = engine_id
    if scene.render.engine != engine_id:  # Blender silently falls back on unknown engines
        raise RuntimeError(f"could not select engine {engine_id!r} (got {scene.render.engine})")
    adapter = ENGINE_ADAPTERS.get(engine_id)
    if adapter is None:
        raise KeyError(f"no settings adapter for engine {engine_id!r}")
    adapter(scene, samples, seed, **engine_options)

    vl = scene.view_layers[0]
    want_depth = "Depth" in passes
    vl.use_pass_combined = True
    vl.use_pass_z = want_depth
    scene.render.use_persistent_data = bool(persistent_data)
    multilayer = want_depth

    with _tempdir(keep_dir) as d:
        path = os.path.join(d, f"{engine_id.lower()}_s{seed}_n{samples}.exr")
        if os.path.exists(path):
            os.remove(path)
        _configure_output(scene, path, multilayer)
        _force_sync(scene)
        t0 = time.perf_counter()
        bpy.ops.render.render(write_still=True, scene=scene.name)
        dt = time.perf_counter() - t0
        if not os.path.exists(path):
            raise RuntimeError(f"{engine_id} render wrote no image ({path})")
        arrays = read_exr(path)

    out = RenderOutput()
    for k in passes:
        if k not in arrays:
            raise KeyError(f"pass {k!r} missing from output (got {sorted(arrays)})")
        out[k] = arrays[k]
    h, w = scene.render.resolution_y, scene.render.resolution_x
    pct = scene.render.resolution_percentage / 100.0
    exp_shape = (int(h * pct), int(w * pct))
    if out["Combined"].shape[:2] != exp_shape:
        raise RuntimeError(f"unexpected image size {out['Combined'].shape} (want {exp_shape})")
    out.seconds, out.engine, out.samples, out.seed = dt, engine_id, int(samples), int(seed)
    return out


def render_cycles(scene, samples, seed, light_tree=True, passes=("Combined",), threads=None,
                  persistent_data=False, keep_dir=None):
    """Render with Cycles configured for direct-lighting comparisons (see configure_cycles)."""
    return render_engine(scene, "CYCLES", samples, seed, passes=passes, light_tree=light_tree,
                         threads=threads, persistent_data=persistent_data, keep_dir=keep_dir)


def render_seeds(scene, engine_id, samples, seeds, **kw):
    """Render K independent seeds; returns (stack (K, H, W, 4) float32, list of seconds)."""
    imgs, secs = [], []
    for s in seeds:
        o = render_engine(scene, engine_id, samples, s, **kw)
        imgs.append(o["Combined"])
        secs.append(o.seconds)
    return np.stack(imgs), secs


def save_png(path, rgba, exposure=0.0):
    """Debug helper: write a linear (H, W, 3|4) bottom-first image as sRGB PNG via bpy."""
    img = np.clip(np.asarray(rgba, np.float32)[..., :3] * (2.0 ** exposure), 0, None)
    h, w = img.shape[:2]
    srgb = np.where(img <= 0.0031308, 12.92 * img, 1.055 * np.power(img, 1 / 2.4) - 0.055)
    buf = np.ones((h, w, 4), np.float32)
    buf[..., :3] = np.clip(srgb, 0, 1)
    im = bpy.data.images.new("restir_dbg_png", w, h, alpha=True, float_buffer=False)
    im.colorspace_settings.name = "Non-Color"
    im.pixels.foreach_set(buf.ravel())
    im.filepath_raw = path
    im.file_format = "PNG"
    im.save()
    bpy.data.images.remove(im)
