# The RESTIR RenderEngine: export -> native scene -> progressive tiled render -> Blender passes.
import math
import time
import traceback

import bpy
import numpy as np

from . import native, viewport
from .export import ExportCancelled, ExportError, crop_camera, export_motion_step, export_scene, support
from .export.memory import format_bytes
from .utils import Warnings, apply_film_exposure, film_exposure, pixel_filter_type, run_cancellable

# Each native render() call should take about this long so that cancel and the image editor
# stay responsive without the per-call overhead mattering.
TARGET_CALL_SECONDS = 0.15
# Intermediate image updates (readback + foreach_set + update_result) at most this often.
DISPLAY_INTERVAL = 0.5
STATS_INTERVAL = 0.5


def border_window(render_settings, width, height):
    """Pixel window (x0, y0, w, h) of a border render, row 0 = bottom, or None.

    Blender truncates border * resolution to int (verified with bpy 5.0.1).
    """
    rd = render_settings
    if not rd.use_border:
        return None
    f32 = np.float32
    x0 = int(f32(rd.border_min_x) * f32(width))
    x1 = int(f32(rd.border_max_x) * f32(width))
    y0 = int(f32(rd.border_min_y) * f32(height))
    y1 = int(f32(rd.border_max_y) * f32(height))
    x0, y0 = max(0, min(x0, width)), max(0, min(y0, height))
    x1, y1 = max(x0, min(x1, width)), max(y0, min(y1, height))
    if (x0, y0, x1, y1) == (0, 0, width, height):
        return None
    return x0, y0, x1 - x0, y1 - y0


def _render_threads(scene):
    t = int(scene.restir.threads)
    if t == 0 and scene.render.threads_mode == "FIXED":
        t = int(scene.render.threads)
    return max(0, t)


def _count(n, word):
    n = int(n)
    return f"{n} {word}{'' if n == 1 else 's'}"


def _user_lights(report, world):
    """Lights as the user counts them: the core's light count includes the world light (built
    when the world colour is finite and not black, and its map if any is not), which the status
    line must not call a light."""
    if "world_light" in report:
        has_world = bool(report["world_light"])
    else:
        w = np.asarray(world, dtype=np.float64)
        has_world = bool(np.isfinite(w).all() and (w > 0).any())
    return max(0, int(report.get("lights", 0)) - int(has_world))


def _clock(seconds):
    """Blender's status-bar time format: MM:SS.hh, or HH:MM:SS.hh from one hour."""
    cs = int(round(max(0.0, seconds) * 100))
    h, rest = divmod(cs, 360000)
    m, rest = divmod(rest, 6000)
    s, hs = divmod(rest, 100)
    return f"{h:02d}:{m:02d}:{s:02d}.{hs:02d}" if h else f"{m:02d}:{s:02d}.{hs:02d}"


class _TimeBudget:
    """scene.restir.time_limit, as Cycles' render.time_limit: the clock starts after export and the
    BVH build (Cycles also leaves out synchronisation), 0 means no limit. The count setting
    (passes or samples) stays the maximum. The next unit of work is started only if the mean
    unit so far still fits, so the budget is not overrun by more than one unit's spread; the
    caller always completes the first full pass or sample."""

    def __init__(self, scene):
        self.limit = max(0.0, float(scene.restir.time_limit))
        self.start = time.perf_counter()

    def elapsed(self):
        return time.perf_counter() - self.start

    def units_that_fit(self, units_done):
        """How many more units (passes, samples) fit in the budget at the mean rate so far."""
        if self.limit <= 0.0 or units_done <= 0:
            return math.inf
        t = self.elapsed()
        return max(0, math.floor((self.limit - t) / max(t / units_done, 1e-9)))

    def exhausted(self, units_done):
        return self.units_that_fit(units_done) < 1

    def remaining(self, units_done, units_left):
        t = self.elapsed()
        est = units_left * t / units_done if units_done > 0 else 0.0
        return min(est, max(0.0, self.limit - t)) if self.limit > 0.0 else est

    def progress(self, units_done, units_total):
        frac = units_done / max(1, units_total)
        if self.limit > 0.0:
            frac = max(frac, self.elapsed() / self.limit)
        return min(1.0, frac)

    def text(self, units_done, units_left):
        return f"Time {_clock(self.elapsed())} | Remaining {_clock(self.remaining(units_done, units_left))}"


def _find_layer(result, name):
    for layer in result.layers:
        if layer.name == name:
            return layer
    return result.layers[0]


# Light passes: Blender pass name -> (view-layer toggle, native LightPass). Cycles' names, and
# EEVEE's "Shadow"; direct light only, so no Indirect passes (docs/passes.md).
LIGHT_PASSES = {
    "Diffuse Direct": ("use_pass_diffuse_direct", "DIFFUSE_DIRECT"),
    "Diffuse Color": ("use_pass_diffuse_color", "DIFFUSE_COLOR"),
    "Glossy Direct": ("use_pass_glossy_direct", "GLOSSY_DIRECT"),
    "Glossy Color": ("use_pass_glossy_color", "GLOSSY_COLOR"),
    "Emission": ("use_pass_emit", "EMISSION"),
    "Environment": ("use_pass_environment", "ENVIRONMENT"),
    "Shadow": ("use_pass_shadow", "SHADOW"),
}


def lightgroup_names(view_layer):
    """The view layer's light groups, in order (each gets a Combined_<name> pass)."""
    return [lg.name for lg in getattr(view_layer, "lightgroups", ()) if lg.name]


def light_passes_wanted(view_layer):
    """True when the view layer asks for any light pass (the core then accumulates them)."""
    return any(getattr(view_layer, toggle, False) for toggle, _ in LIGHT_PASSES.values())


class _PassWriter:
    """Copies native buffers into the Blender result (row 0 = bottom on both sides)."""

    # pass name -> (channels, native reader name, or (reader, LightPass value name))
    PASSES = {
        "Combined": (4, "read_combined"),
        "Depth": (1, "read_depth"),
        "Normal": (3, "read_normal"),
        "Denoising Normal": (3, "read_normal"),
        "Denoising Albedo": (3, "read_albedo"),
        **{name: (3, ("read_light_pass", value)) for name, (_, value) in LIGHT_PASSES.items()},
    }

    # Passes computed once per render, not read from the renderer: name -> channels.
    STATIC = {"Vector": 4}

    # Light passes that Film exposure scales, as Cycles does (not the colour passes or Shadow).
    EXPOSED = {("read_light_pass", v) for v in ("EMISSION", "ENVIRONMENT", "DIFFUSE_DIRECT", "GLOSSY_DIRECT")}

    def __init__(self, layer, width, height, exposure=1.0, lightgroups=()):
        self.layer = layer
        self.width, self.height = width, height
        self.exposure = exposure  # Cycles' film exposure: Combined's RGB and the light passes
        self.buffers = {}
        # Light groups: "Combined_<name>", the group's index in the view layer.
        self.specs = dict(self.PASSES)
        for i, name in enumerate(lightgroups):
            self.specs[f"Combined_{name}"] = (3, ("read_light_group", i))
        passes = {p.name: p for p in layer.passes}
        self.passes = {n: passes[n] for n in (*self.specs, *self.STATIC) if n in passes}
        self.static = {}  # pass name -> buffer computed once per render (the Vector pass)

    def names(self):
        return tuple(self.specs)

    def _buffer(self, reader, channels):
        # Reused across progressive updates: one allocation per reader and frame.
        buf = self.buffers.get(reader)
        if buf is None:
            buf = self.buffers[reader] = np.zeros(self.width * self.height * channels,
                                                  dtype=np.float32)
        return buf

    def wants(self, name):
        return name in self.passes

    def set_static(self, name, buf):
        """A pass computed once (STATIC), written once: the render result is one object for the
        whole render, so progressive updates leave it as it is."""
        self.static[name] = buf
        if name in self.passes:
            self.passes[name].rect.foreach_set(buf)

    def write(self, renderer, names):
        fresh = set()
        for name in names:
            bpass = self.passes.get(name)
            if bpass is None:
                continue
            channels, reader = self.specs[name]
            method = reader[0] if isinstance(reader, tuple) else reader
            if not hasattr(renderer, method):
                continue  # Reference mode has no light groups: the pass stays black
            buf = self._buffer(reader, channels)
            if reader not in fresh:
                if method == "read_light_pass":
                    getattr(renderer, method)(getattr(native.module().LightPass, reader[1]), buf)
                elif isinstance(reader, tuple):
                    getattr(renderer, method)(reader[1], buf)
                else:
                    getattr(renderer, method)(buf)
                if reader == "read_combined" and getattr(renderer, "film_exposure_applies", True):
                    apply_film_exposure(buf, self.exposure)
                elif (reader in self.EXPOSED or method == "read_light_group") and self.exposure != 1.0:
                    with np.errstate(over="ignore"):
                        np.minimum(buf * np.float32(self.exposure), np.float32(3.4e38), out=buf)
                # The core guarantees finite output; isfinite().all() is cheap insurance.
                if not np.isfinite(buf).all():
                    np.nan_to_num(buf, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
                fresh.add(reader)
            bpass.rect.foreach_set(buf)


class RestirRenderEngine(bpy.types.RenderEngine):
    bl_idname = "RESTIR"
    bl_label = "RESTIR"
    bl_use_postprocess = True
    bl_use_eevee_viewport = True
    bl_use_shading_nodes_custom = False
    bl_use_preview = False

    def __init__(self, *args, **kwargs):
        # bpy 5.0 passes arguments to __init__; the old no-argument form breaks render().
        super().__init__(*args, **kwargs)
        self._last_stats = 0.0

    # ---- viewport (Rendered shading): all logic lives in viewport.py ---------------------------
    def view_update(self, context, depsgraph):
        viewport.view_update(self, context, depsgraph)

    def view_draw(self, context, depsgraph):
        viewport.view_draw(self, context, depsgraph)

    # ---- passes -------------------------------------------------------------------------------
    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", "COLOR")
        if renderlayer.use_pass_z:
            self.register_pass(scene, renderlayer, "Depth", 1, "Z", "VALUE")
        if renderlayer.use_pass_normal:
            self.register_pass(scene, renderlayer, "Normal", 3, "XYZ", "VECTOR")
        if renderlayer.use_pass_vector:
            self.register_pass(scene, renderlayer, "Vector", 4, "XYZW", "VECTOR")
        for name, (toggle, _) in LIGHT_PASSES.items():
            if getattr(renderlayer, toggle, False):
                self.register_pass(scene, renderlayer, name, 3, "RGB", "COLOR")
        for name in lightgroup_names(renderlayer):
            self.register_pass(scene, renderlayer, f"Combined_{name}", 3, "RGB", "COLOR")
        settings = getattr(scene, "restir", None)
        if settings is None or settings.use_denoising_passes:
            self.register_pass(scene, renderlayer, "Denoising Normal", 3, "XYZ", "VECTOR")
            self.register_pass(scene, renderlayer, "Denoising Albedo", 3, "RGB", "COLOR")

    # ---- final render -------------------------------------------------------------------------
    def render(self, depsgraph):
        result = None
        try:
            width, height = int(self.resolution_x), int(self.resolution_y)
            layer_name = depsgraph.view_layer.name
            # Begin the result first: bpy 5.0.1 segfaults on write_still if a render ends
            # without one (docs/robustness-notes.md, Render results), so every path below must
            # reach end_result.
            result = self.begin_result(0, 0, width, height, layer=layer_name)
            if result is None:
                raise RuntimeError("Blender returned no render result")
            self._render_frame(depsgraph, result, width, height, layer_name)
        except KeyboardInterrupt:
            self.report({"WARNING"}, "RESTIR: render interrupted")
        except ExportCancelled:  # Esc during the export: a cancel, not a failure
            self.update_stats("", "Cancelled during export")
        except native.BuildCancelled:  # Esc while Embree built the BVH
            self.update_stats("", "Cancelled while building the BVH")
        except Exception as exc:  # noqa: BLE001 - every failure must become a Blender error
            self._fail(exc)
        finally:
            if result is not None:
                self.end_result(result)

    def _fail(self, exc):
        if isinstance(exc, (ExportError, native.NativeUnavailable)):
            msg = f"RESTIR: {exc}"
        else:
            msg = f"RESTIR: {type(exc).__name__}: {exc}"
            traceback.print_exc()
        self.error_set(msg)
        self.report({"ERROR"}, msg)

    def _cancel_requested(self):
        # One indirection so tests can simulate Esc: bpy resolves RNA methods such as
        # test_break before Python class attributes, so those cannot be overridden.
        return self.test_break()

    def _stats(self, text, force=False):
        now = time.perf_counter()
        if force or now - self._last_stats >= STATS_INTERVAL:
            self._last_stats = now
            self.update_stats("", text)

    def _render_frame(self, depsgraph, result, width, height, layer_name):
        # The evaluated scene carries animated settings (e.g. keyframed samples or filter).
        scene = depsgraph.scene_eval
        settings = scene.restir
        rd = scene.render
        prefix = f"{scene.name}, {layer_name}"

        self._stats(f"{prefix} | Exporting scene", force=True)
        native.module()  # fail early and clearly if the core is missing
        # test_break itself, not _cancel_requested: tests count the polls of the render loops.
        sd = export_scene(depsgraph, width, height, camera_object=self.camera_override,
                          should_cancel=self.test_break)

        # Border: render only the window with a camera that images exactly those pixels.
        win = border_window(rd, width, height)
        rw, rh = width, height
        if win is not None:
            rw, rh = int(result.resolution_x), int(result.resolution_y)
            sd.camera = crop_camera(sd.camera, width, height, win[0], win[1], rw, rh)
            sd.width, sd.height = rw, rh
        if rw < 1 or rh < 1:
            raise ExportError(f"Nothing to render ({rw}x{rh} pixels)")

        self._stats(f"{prefix} | Building BVH ({sd.num_triangles} triangles)", force=True)
        nscene, report = native.build_native_scene(sd, should_cancel=self.test_break)

        warnings = Warnings()
        warnings.extend(sd.warnings)
        warnings.extend(report.get("warnings", ()))
        nonfinite = int(report.get("dropped_nonfinite", 0))
        if nonfinite and not any("non-finite" in w for w in report.get("warnings", ())):
            warnings.add(f"{nonfinite} triangles with non-finite vertices skipped")
        # Every warning, none dropped: the report (Info editor, console), the stats count below
        # and the Scene Support panel (export/support.py) all get the full list.
        support.record(scene.name, support.F12, warnings, view_layer=layer_name)
        if warnings:
            self.report({"WARNING"}, support.report_lines(warnings))

        groups = lightgroup_names(depsgraph.view_layer)
        writer = _PassWriter(_find_layer(result, layer_name), rw, rh, film_exposure(scene), groups)
        suffix = f" | {_count(report.get('triangles', 0), 'triangle')}, " \
            f"{_count(_user_lights(report, sd.world), 'light')}"
        n_tex = int(report.get("textures", 0))
        if n_tex:
            tex_mem = format_bytes(int(report.get("texture_bytes", 0)))
            suffix += f", {_count(n_tex, 'texture')} ({tex_mem})"
            self.report({"INFO"}, f"RESTIR: {_count(n_tex, 'image texture')}, {tex_mem} of texels")
        if int(report.get("world_map_bytes", 0)) and report.get("world_light"):
            h, w = sd.world_map.pixels.shape[:2]
            suffix += f", world map {w}x{h} ({format_bytes(int(report['world_map_bytes']))})"
        if warnings:
            suffix += f" | {_count(len(warnings), 'warning')}"
        if writer.wants("Vector"):
            self._stats(f"{prefix} | Vector pass (previous and next frame)", force=True)
            writer.set_static("Vector", self._vector_pass(depsgraph, nscene, sd.camera, width, height, win,
                                                          rw, rh, scene))
        if settings.render_mode == "REFERENCE":
            params = native.reference_params(
                seed=settings.seed, threads=_render_threads(scene),
                filter_width=float(rd.filter_size), film_transparent=bool(rd.film_transparent),
                filter_type=pixel_filter_type(scene), light_tree=bool(settings.use_light_tree))
            renderer = native.reference_renderer(nscene, rw, rh, params)
            renderer.enable_light_passes(light_passes_wanted(depsgraph.view_layer))
            renderer.enable_light_groups(len(groups))
            self._progressive(renderer, writer, result, int(settings.samples), prefix, suffix,
                              _TimeBudget(scene))
        else:
            self._render_restir(scene, nscene, writer, result, rw, rh, prefix, suffix,
                                layer_name, win, light_passes_wanted(depsgraph.view_layer), len(groups))

    def _vector_pass(self, depsgraph, nscene, camera, width, height, win, rw, rh, scene):
        """Blender's Vector pass, as Cycles makes it without motion blur: the camera and the
        objects at the previous and the next frame (RenderEngine.frame_set, then back), each
        pixel's surface projected through them (docs/passes.md, Vector)."""
        frame = int(depsgraph.scene.frame_current)
        subframe = float(depsgraph.scene.frame_subframe)
        steps = []
        try:
            for f in (frame - 1, frame + 1):
                self.frame_set(f, subframe)
                try:
                    step = export_motion_step(depsgraph, f, width, height, camera_object=self.camera_override,
                                              should_cancel=self.test_break)
                except ExportError as exc:
                    # A camera that cannot render at that frame: that half of the vectors is 0.
                    self.report({"WARNING"}, f"RESTIR: Vector pass without frame {f}: {exc}")
                    steps.append(None)
                    continue
                if win is not None:
                    step.camera = crop_camera(step.camera, width, height, win[0], win[1], rw, rh)
                steps.append(step)
        finally:
            self.frame_set(frame, subframe)
        rd = scene.render
        return native.vector_pass(nscene, camera, steps[0], steps[1], rw, rh,
                                  filter_width=float(rd.filter_size), filter_type=pixel_filter_type(scene),
                                  seed=int(scene.restir.seed), threads=_render_threads(scene))

    # ---- ReSTIR / RIS / BRDF modes --------------------------------------------------------------
    def _run_cancellable(self, session):
        """Runs one native frame on a worker thread (the GIL is released inside) while this thread
        polls test_break(), so Esc is honoured within ~50 ms even when a frame takes seconds."""
        stats, cancelled = run_cancellable(session.render_frame, self._cancel_requested, session.cancel,
                                           name="restir-frame")
        return stats or {}, cancelled

    def _render_restir(self, scene, nscene, writer, result, width, height, prefix, suffix, layer_name, win,
                       light_passes=False, light_groups=0):
        settings = scene.restir
        rd = scene.render
        params = native.restir_params(
            settings, seed=settings.seed, threads=_render_threads(scene),
            filter_width=float(rd.filter_size), film_transparent=bool(rd.film_transparent),
            filter_type=pixel_filter_type(scene))
        frame = int(scene.frame_current)
        key = (scene.name, layer_name, width, height, win)
        session = _SESSIONS.take(key, frame) if self.is_animation else None
        warmup = 0
        if session is None:
            session = native.restir_session(width, height, params)
            warmup = int(settings.warmup_frames)
        else:
            session.set_params(params)
        session.enable_light_passes(light_passes)  # no-op for a kept session already set so
        session.enable_light_groups(int(light_groups))
        session.set_scene(nscene)
        frames = int(settings.frames)
        budget = _TimeBudget(scene)
        stats = {}
        rays = 0
        cancelled = out_of_time = False  # out_of_time: the budget ended the render early
        warm_done = avg_done = 0
        last_display = budget.start
        while avg_done < frames:
            done = warm_done + avg_done
            if budget.exhausted(done):
                if avg_done > 0:
                    out_of_time = True
                    break
                # At least one averaged pass: the rest of the warm-up is skipped instead.
                out_of_time = out_of_time or warm_done < warmup
                warmup = warm_done
            in_warmup = warm_done < warmup
            if not in_warmup and avg_done == 0:
                session.reset_accumulation()
            stats, cancelled = self._run_cancellable(session)
            if cancelled or stats.get("cancelled"):
                cancelled = True
                break
            rays += sum(int(v) for k, v in stats.items() if k.endswith("_rays") and k != "invalid_rays")
            if in_warmup:
                warm_done += 1
            else:
                avg_done += 1
            done, left = warm_done + avg_done, (warmup - warm_done) + (frames - avg_done)
            self.update_progress(budget.progress(done, done + left))
            # "Pass", not "Frame": Blender's status bar already shows the animation frame.
            label, n, of = ("Warm-up", warm_done, warmup) if in_warmup else ("Pass", avg_done, frames)
            self._stats(f"{prefix} | {label} {n}/{of} | {budget.text(done, left)} | "
                        f"{stats.get('ms_total', 0.0):.0f} ms/pass{suffix}")
            now = time.perf_counter()
            if avg_done > 0 and now - last_display >= DISPLAY_INTERVAL and avg_done < frames:
                writer.write(_result_view(session, settings), ("Combined",))
                self.update_result(result)
                last_display = now
        if session.accumulated_frames == 0 and not cancelled:
            raise RuntimeError("no frame was rendered")
        writer.write(_result_view(session, settings), writer.names())
        self.update_result(result)
        _LAST_STATS.clear()
        _LAST_STATS.update(stats)
        _LAST_STATS["seconds"] = budget.elapsed()
        _LAST_STATS["frames"] = int(session.accumulated_frames)
        _LAST_STATS["warmup_frames"] = warm_done
        _LAST_STATS["time_limit"] = budget.limit
        _LAST_STATS["time_limit_reached"] = out_of_time
        _LAST_STATS["total_rays"] = rays
        state = "Cancelled" if cancelled else "Time limit reached" if out_of_time else "Finished"
        self._stats(f"{prefix} | {state}, {session.accumulated_frames}/{frames} passes | "
                    f"Time {_clock(budget.elapsed())}{suffix}", force=True)
        if self.is_animation and not cancelled:
            _SESSIONS.keep(key, frame, session)
        if not cancelled:
            self.update_progress(1.0)

    def _progressive(self, renderer, writer, result, samples, prefix, suffix, budget):
        num_tiles = max(1, int(renderer.num_tiles))
        total = samples * num_tiles
        done_units = 0
        cost = None          # seconds per (sample x tile), running estimate
        batch = 1            # samples per sweep over the tiles
        tile_chunk = 1
        sample = 0
        last_display = time.perf_counter()
        cancelled = out_of_time = False
        while sample < samples and not cancelled:
            # The time limit is checked between whole samples (every pixel gets the same count);
            # the first sample is always completed.
            fits = budget.units_that_fit(sample)
            if fits < 1:
                out_of_time = True
                break
            batch = int(min(batch, fits))
            s_end = min(samples, sample + batch)
            n_s = s_end - sample
            tile = 0
            while tile < num_tiles:
                t_end = min(num_tiles, tile + tile_chunk)
                t0 = time.perf_counter()
                renderer.render(sample, s_end, tile, t_end)
                dt = time.perf_counter() - t0
                # Floor the estimate: a timer tick of 0 must not turn into a division by zero.
                unit = max(dt / (n_s * (t_end - tile)), 1e-9)
                cost = unit if cost is None else 0.5 * cost + 0.5 * unit
                done_units += n_s * (t_end - tile)
                tile = t_end
                # Size the next call to about TARGET_CALL_SECONDS.
                tile_chunk = int(min(num_tiles, max(1, TARGET_CALL_SECONDS / (cost * n_s))))
                # Samples done, counting the tiles of the current sweep as a fraction.
                units = done_units / num_tiles
                self.update_progress(budget.progress(units, samples))
                self._stats(f"{prefix} | Sample {sample + 1}/{samples} | "
                            f"{budget.text(units, samples - units)}{suffix}")
                if self._cancel_requested():
                    cancelled = True
                    break
                now = time.perf_counter()
                if now - last_display >= DISPLAY_INTERVAL and tile < num_tiles:
                    writer.write(renderer, ("Combined",))
                    self.update_result(result)
                    last_display = now
            if cancelled:
                break
            sample = s_end
            # Small frames: let one call cover several samples of all tiles (at most doubling).
            sweep = cost * num_tiles
            batch = int(max(1, min(2 * batch, TARGET_CALL_SECONDS / sweep)))
            now = time.perf_counter()
            if now - last_display >= DISPLAY_INTERVAL and sample < samples:
                writer.write(renderer, ("Combined",))
                self.update_result(result)
                last_display = now
        writer.write(renderer, writer.names())
        self.update_result(result)
        done = int(renderer.samples_done)
        _LAST_STATS.clear()
        _LAST_STATS.update(samples=done, seconds=budget.elapsed(), time_limit=budget.limit,
                           time_limit_reached=out_of_time)
        state = "Cancelled" if cancelled else "Time limit reached" if out_of_time else "Finished"
        self._stats(f"{prefix} | {state}, sample {done}/{samples} | Time {_clock(budget.elapsed())}"
                    f"{suffix}", force=True)
        if not cancelled:
            self.update_progress(1.0)


class _AccumulatedView:
    """Adapts a RestirSession to the reader names _PassWriter expects."""

    def __init__(self, session):
        self.s = session

    def read_combined(self, out):
        self.s.read_accumulated(out)

    def read_depth(self, out):
        self.s.read_depth(out)

    def read_normal(self, out):
        self.s.read_normal(out)

    def read_albedo(self, out):
        self.s.read_albedo(out)

    def read_light_pass(self, light_pass, out):
        self.s.read_light_pass(light_pass, out)

    def read_light_group(self, group, out):
        self.s.read_light_group(group, out)


class _DebugView(_AccumulatedView):
    """Combined = a debug view of the last frame (scene.restir.debug_view, rn.DebugView)."""

    film_exposure_applies = False  # a debug view shows values (normals, history length), not light

    def __init__(self, session, view):
        super().__init__(session)
        self.view = getattr(native.module().DebugView, view)

    def read_combined(self, out):
        self.s.read_debug(self.view, out)


def _result_view(session, settings):
    view = getattr(settings, "debug_view", "NONE")
    return _AccumulatedView(session) if view == "NONE" else _DebugView(session, view)


class _SessionCache:
    """Keeps the ReSTIR session of an animation render between frames: Blender creates a new
    engine for every frame (unless persistent data is on), but frame N must reuse frame N-1's
    reservoirs. One session is kept; it is reused only for the next frame of the same scene,
    view layer and resolution."""

    def __init__(self):
        self.key = None
        self.frame = None
        self.session = None

    def take(self, key, frame):
        if self.session is not None and self.key == key and self.frame is not None and \
                frame == self.frame + 1:
            s = self.session
        else:
            s = None
        self.clear()
        return s

    def keep(self, key, frame, session):
        self.key, self.frame, self.session = key, frame, session

    def clear(self):
        self.key = self.frame = self.session = None


_SESSIONS = _SessionCache()
# Counters of the last ReSTIR render (for tools/demo.py and tests).
_LAST_STATS = {}


def last_render_stats():
    return dict(_LAST_STATS)


classes = (RestirRenderEngine,)


@bpy.app.handlers.persistent
def _release_kept_session(*_args):
    # The end of a render job (the last frame of an animation, or Esc): the session kept for a
    # next frame has none. Without this it lives until the interpreter exits, where nanobind
    # reports every native object still alive as a leak.
    _SESSIONS.clear()


_HANDLERS = (bpy.app.handlers.render_complete, bpy.app.handlers.render_cancel)


def register():
    for c in classes:
        bpy.utils.register_class(c)
    for h in _HANDLERS:
        if _release_kept_session not in h:
            h.append(_release_kept_session)


def unregister():
    _SESSIONS.clear()
    for h in _HANDLERS:
        while _release_kept_session in h:
            h.remove(_release_kept_session)
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
