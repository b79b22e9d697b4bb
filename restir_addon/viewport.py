# Viewport ("Rendered" shading) for the RESTIR engine: a persistent ViewportSession per viewport
# that keeps one native RestirSession and a cache of exported meshes/materials, plus the thin
# view_update / view_draw layer the RenderEngine delegates to (docs/viewport.md).
#
# Everything except _draw_texture() runs without a GPU, so the session is tested headlessly with
# real depsgraphs (tests/addon/test_viewport.py). Blender calls view_update on depsgraph changes
# and view_draw on every redraw (camera navigation triggers only view_draw), both on the main
# thread; each draw renders at most one ReSTIR frame.
import atexit
import itertools
import math
import threading
import time
import traceback
import weakref
from collections import Counter
from dataclasses import astuple, dataclass

import bpy
import numpy as np

from . import native, oidn, operators
from .export import CameraData, SceneData
from .export import mesh as _mesh
from .export import support
from .export.camera import export_camera
from .export.depsgraph import collect_objects
from .export.material import convert_material
from .export.world import export_world_split
from .utils import (DenoisingDataAverage, Warnings, apply_film_exposure, film_exposure,
                    matrix_to_numpy, pixel_filter_type)

# Frames accumulated before the viewport stops rendering (and stops requesting redraws).
VIEWPORT_MAX_FRAMES = 1024
# RGBA16F turns anything above this into Inf (a black viewport after the view transform).
HALF_MAX = 65504.0
# Scene edits (geometry, lights, materials, world) reset the temporal history; camera moves and
# settings changes never do. With the history kept, the current core converges slowly to a wrong
# value after an edit (a deleted occluder's shadow is still at 50 % after 12 frames, a moved
# light's new spot 30 % too dark after 24 frames; docs/viewport.md), so correctness wins here.
KEEP_HISTORY_ON_EDIT = False
# ID types whose updates mean "re-convert the materials" (node trees carry the shader values).
_MATERIAL_UPDATE_TYPES = ("Material", "ShaderNodeTree", "Image", "Texture")


# ---- View (viewport camera) ---------------------------------------------------------------------

@dataclass(frozen=True)
class ViewParams:
    """The viewport camera in the units of native/API.md Camera, plus the image size.

    Plain, hashable and comparable: view_draw builds one per redraw and compares it with the
    last one to detect navigation."""
    world_from_camera: tuple    # 16 floats, row-major; looks down -Z, +Y up, no scale
    perspective: bool
    half_width: float           # perspective: on the z=-1 plane; ortho: world units
    half_height: float
    shift_x: float = 0.0
    shift_y: float = 0.0
    clip_start: float = 0.01
    clip_end: float = 1000.0
    width: int = 64
    height: int = 64

    @property
    def size(self):
        return (self.width, self.height)

    def matrix(self):
        return np.array(self.world_from_camera, dtype=np.float64).reshape(4, 4)

    def camera_data(self):
        return CameraData(
            type="PERSPECTIVE" if self.perspective else "ORTHOGRAPHIC",
            world_from_camera=np.ascontiguousarray(self.matrix(), dtype=np.float32),
            half_width=self.half_width, half_height=self.half_height,
            shift_x=self.shift_x, shift_y=self.shift_y,
            clip_start=self.clip_start, clip_end=self.clip_end)


def _m4(m):
    return tuple(float(x) for x in np.asarray(matrix_to_numpy(m, dtype=np.float64)).reshape(-1))


def view_from_matrices(view_matrix, window_matrix, width, height, is_perspective=True):
    """ViewParams from RegionView3D matrices (view = world->view, window = projection).

    Inverts Blender's perspective_m4 / orthographic_m4:
      perspective: W00 = 2n/(r-l), W02 = (r+l)/(r-l), W22 = -(f+n)/(f-n), W23 = -2fn/(f-n)
      ortho:       W00 = 2/(r-l),  W03 = -(r+l)/(r-l), W22 = -2/(f-n),    W23 = -(f+n)/(f-n)
    An ortho viewport has a negative near plane (the view origin sits inside the scene); the
    core needs clip_start >= 0, so the origin is moved back along +Z by -near instead."""
    V = np.array(matrix_to_numpy(view_matrix, dtype=np.float64))
    W = np.array(matrix_to_numpy(window_matrix, dtype=np.float64))
    world_from_camera = np.linalg.inv(V)
    for c in range(3):  # the view matrix is orthonormal; be safe against drift
        n = np.linalg.norm(world_from_camera[:3, c])
        if n > 0:
            world_from_camera[:3, c] /= n
    if is_perspective:
        hw, hh = 1.0 / W[0, 0], 1.0 / W[1, 1]
        sx, sy = W[0, 2] * hw, W[1, 2] * hh
        near = W[2, 3] / (W[2, 2] - 1.0)
        far = W[2, 3] / (W[2, 2] + 1.0)
    else:
        hw, hh = 1.0 / W[0, 0], 1.0 / W[1, 1]
        sx, sy = -W[0, 3] * hw, -W[1, 3] * hh
        near = (W[2, 3] + 1.0) / W[2, 2]
        far = (W[2, 3] - 1.0) / W[2, 2]
        if near < 0.0:
            world_from_camera[:3, 3] += world_from_camera[:3, 2] * (-near)
            far -= near
            near = 0.0
    near = max(0.0, float(near)) if math.isfinite(near) else 0.0
    far = float(far) if math.isfinite(far) and far > near else near + 1e6
    return ViewParams(world_from_camera=_m4(world_from_camera), perspective=bool(is_perspective),
                      half_width=float(hw), half_height=float(hh), shift_x=float(sx),
                      shift_y=float(sy), clip_start=near, clip_end=far,
                      width=max(1, int(width)), height=max(1, int(height)))


def view_from_region(context, pixel_size=1):
    """ViewParams of the 3D viewport in context (context.region + context.region_data), at
    1/pixel_size resolution (scaled_view). GPU-free."""
    region, rv3d = context.region, context.region_data
    full = view_from_matrices(rv3d.view_matrix, rv3d.window_matrix, region.width, region.height,
                              bool(rv3d.is_perspective))
    return scaled_view(full, pixel_size)[0]


def view_from_camera_object(obj, width, height, depsgraph=None):
    """ViewParams looking through a camera object exactly as a final render would (tests,
    and scripts that drive a ViewportSession without a viewport)."""
    scene = depsgraph.scene_eval if depsgraph is not None else bpy.context.scene
    if depsgraph is not None:
        obj = obj.evaluated_get(depsgraph)
    rd = scene.render
    cd = export_camera(obj, width, height, float(rd.pixel_aspect_x), float(rd.pixel_aspect_y))
    return ViewParams(world_from_camera=_m4(cd.world_from_camera),
                      perspective=cd.type == "PERSPECTIVE",
                      half_width=float(cd.half_width), half_height=float(cd.half_height),
                      shift_x=float(cd.shift_x), shift_y=float(cd.shift_y),
                      clip_start=float(cd.clip_start), clip_end=float(cd.clip_end),
                      width=int(width), height=int(height))


# ---- Depsgraph updates ----------------------------------------------------------------------------

@dataclass
class Changes:
    """What depsgraph.updates said, as plain data (the update items die with the callback)."""
    geometry: set = None        # original session_uid of objects/meshes with geometry updates
    materials: bool = False     # a material, shader node tree or image changed
    count: int = 0              # update items seen

    def __post_init__(self):
        if self.geometry is None:
            self.geometry = set()

    def merge(self, other):
        self.geometry |= other.geometry
        self.materials = self.materials or other.materials
        self.count += other.count
        return self


def _uid(idblock):
    orig = getattr(idblock, "original", None) or idblock
    return int(getattr(orig, "session_uid", 0) or 0)


def collect_changes(depsgraph):
    """Changes from depsgraph.updates (valid inside view_update or a depsgraph handler)."""
    ch = Changes()
    for u in depsgraph.updates:
        idb = u.id
        ch.count += 1
        tname = type(idb).__name__
        if tname in _MATERIAL_UPDATE_TYPES or isinstance(idb, (bpy.types.Material,
                                                                  bpy.types.NodeTree)):
            ch.materials = True
        if u.is_updated_geometry and isinstance(idb, (bpy.types.Object, bpy.types.Mesh)):
            ch.geometry.add(_uid(idb))
    return ch


class UpdateRecorder:
    """Captures depsgraph.updates headlessly through bpy.app.handlers.depsgraph_update_post.

    In bpy 5.0.1 (background) nothing calls RenderEngine.view_update, and depsgraph.updates is
    only meaningful inside the evaluation that produced it; the handler fires inside
    bpy.context.evaluated_depsgraph_get() / depsgraph.update() after an edit (docs/viewport.md).
    Use as a context manager; take() returns the merged Changes since the last take()."""

    def __init__(self):
        self._pending = Changes()
        self.calls = 0

    def _handler(self, scene, depsgraph):
        self.calls += 1
        self._pending.merge(collect_changes(depsgraph))

    def __enter__(self):
        bpy.app.handlers.depsgraph_update_post.append(self._handler)
        return self

    def __exit__(self, *exc):
        try:
            bpy.app.handlers.depsgraph_update_post.remove(self._handler)
        except ValueError:
            pass

    def take(self):
        ch, self._pending = self._pending, Changes()
        return ch


# ---- Export cache -----------------------------------------------------------------------------------

class ExportCache:
    """Meshes and materials of the previous syncs, for collect_objects(cache=...).

    Geometry is keyed by the session_uid of the *evaluated* mesh: in bpy 5.0.1 the depsgraph
    creates a new evaluated mesh (new uid, uids are never reused) whenever the geometry is
    re-evaluated, and keeps it through transform, material and light edits (verified, see
    docs/viewport.md). Objects sharing a mesh share the key. A geometry update reported by
    depsgraph.updates for the object also forces a re-export (belt and braces). Pointers are never
    cached (they go stale after undo: docs/robustness-notes.md). Unused entries are swept after
    each sync (deleted / hidden objects)."""

    def __init__(self, counters):
        self.counters = counters
        self.meshes = {}        # key -> (version, MeshData or None)
        self.materials = {}     # material uid -> (MaterialData, [warnings])
        self._versions = itertools.count(1)
        self._version_of = {}   # id(MeshData) -> version, for entries alive in self.meshes
        self.dirty_geometry = set()
        self.exported = []      # names of meshes exported in the current sync
        self._used_meshes = set()
        self._used_materials = set()
        self._done = set()      # geometry keys (re-)exported in this sync

    def begin(self, changes, full=False):
        if full:
            self.meshes.clear()
            self._version_of.clear()
        if full or changes.materials:
            self.materials.clear()
        self.dirty_geometry = set(changes.geometry)
        self.exported = []
        self._used_meshes = set()
        self._used_materials = set()
        self._done = set()

    def geometry(self, obj, num_slots, tangents=False):
        data = obj.data
        key = (int(data.session_uid), bool(tangents))
        self._used_meshes.add(key)
        entry = self.meshes.get(key)
        dirty = key not in self._done and bool(self.dirty_geometry) and (
            _uid(obj) in self.dirty_geometry or
            _uid(getattr(obj.original, "data", None)) in self.dirty_geometry)
        if entry is not None and not dirty:
            return entry[1]
        md = _mesh.extract_mesh(data, name=data.name, num_slots=num_slots, tangents=tangents)
        self._done.add(key)
        self.counters["mesh_exports"] += 1
        self.exported.append(data.name)
        if entry is not None and entry[1] is not None:
            self._version_of.pop(id(entry[1]), None)
        version = next(self._versions)
        self.meshes[key] = (version, md)
        if md is not None:
            self._version_of[id(md)] = version
        return md

    def material(self, mat, warnings):
        key = _uid(mat)
        self._used_materials.add(key)
        entry = self.materials.get(key)
        if entry is None:
            local = Warnings()
            md = convert_material(mat, local)
            self.counters["material_conversions"] += 1
            entry = self.materials[key] = (md, local.messages)
        for w in entry[1]:
            warnings.add(w)
        return entry[0]

    def mesh_version(self, md):
        return self._version_of.get(id(md), 0)

    def sweep(self):
        for key in [k for k in self.meshes if k not in self._used_meshes]:
            md = self.meshes.pop(key)[1]
            if md is not None:
                self._version_of.pop(id(md), None)
        for key in [k for k in self.materials if k not in self._used_materials]:
            del self.materials[key]


# ---- Session --------------------------------------------------------------------------------------

def _render_threads(scene):
    t = int(scene.restir.threads)
    if t == 0 and scene.render.threads_mode == "FIXED":
        t = int(scene.render.threads)
    return max(0, t)


def _params_signature(p):
    groups = ("frame", "presampling", "initial", "temporal", "spatial", "shading")
    sig = []
    for g in groups:
        obj = getattr(p, g)
        for f in sorted(n for n in dir(obj) if not n.startswith("_")):
            v = getattr(obj, f)
            if not callable(v):
                sig.append((g, f, str(v)))
    return tuple(sig)


def _scene_signature(sd, cache):
    """Everything that reaches the native Scene except the camera, as comparable plain data."""
    meshes = tuple(cache.mesh_version(m) for m in sd.meshes)
    inst = tuple((i.key, meshes[i.mesh], np.asarray(i.world_from_object, np.float32).tobytes(),
                  tuple(i.materials)) for i in sd.instances)
    mats = tuple(astuple(m) for m in sd.materials)
    lights = tuple(astuple(ld) for ld in sd.lights)
    world_map = sd.world_map.key if sd.world_map is not None else None
    cam = sd.world_camera
    cam_sig = None if cam is None else (tuple(float(c) for c in cam[0]),
                                        cam[1].key if cam[1] is not None else None)
    return (inst, mats, lights, tuple(float(c) for c in sd.world), world_map, cam_sig)


class _FrameWorker:
    """Runs session.render_frame() on a worker thread (the GIL is released inside).

    Two reasons: view_draw must not block Blender's UI for a whole frame (measured 0.37 s at
    480x270 and 2.1 s at 960x540 on 2 cores), and the native frame leaves flush-to-zero /
    denormals-are-zero set in the MXCSR of its calling thread (measured: float32 1e-39 * 1 == 0
    afterwards), which Blender's main thread must not inherit. The worker never touches bpy."""

    def __init__(self, session, post=None):
        self.session = session
        self.post = post  # called with the session after the frame, on this thread (denoiser)
        self.box = {}
        self.thread = threading.Thread(target=self._work, name="restir-viewport-frame",
                                       daemon=True)
        self.thread.start()

    def _work(self):
        try:
            self.box["stats"] = stats = dict(self.session.render_frame())
        except BaseException as exc:  # noqa: BLE001 - re-raised on the main thread
            self.box["error"] = exc
            return
        if self.post is not None and not stats.get("cancelled"):
            try:
                self.box["post"] = self.post(self.session)
            except Exception as exc:  # noqa: BLE001 - a denoiser failure shows the raw image
                self.box["post_error"] = exc

    @property
    def done(self):
        return not self.thread.is_alive()

    def result(self, timeout=None):
        self.thread.join(timeout)
        if self.thread.is_alive():
            return None
        if "error" in self.box:
            raise self.box["error"]
        return self.box["stats"]


def scaled_view(view, scale):
    """view rendered with scale x scale region pixels per image pixel: ceil(w/scale) x
    ceil(h/scale) pixels whose union covers the region from its bottom-left corner (extents and
    shift adjusted so the image plane is exactly the region's). Returns (view, draw_w, draw_h):
    the texture is drawn over draw_w x draw_h region pixels (>= the region size)."""
    s = max(1, int(scale))
    if s == 1:
        return view, view.width, view.height
    w, h = -(-view.width // s), -(-view.height // s)
    fx, fy = w * s / view.width, h * s / view.height
    hw, hh = view.half_width * fx, view.half_height * fy
    sv = ViewParams(world_from_camera=view.world_from_camera, perspective=view.perspective,
                    half_width=hw, half_height=hh,
                    shift_x=view.shift_x + hw - view.half_width,
                    shift_y=view.shift_y + hh - view.half_height,
                    clip_start=view.clip_start, clip_end=view.clip_end, width=w, height=h)
    return sv, w * s, h * s


# Frame-time budget that picks the resolution scale after each change (navigation, edits), and
# the number of accumulated frames after which an unchanged view is refined (scale halved).
FRAME_BUDGET_MS = 100.0
REFINE_AFTER_FRAMES = 8
MAX_SCALE = 16
# Cost estimate before the first frame was timed (measured: ~3.5 us/pixel on 2 cores).
INITIAL_US_PER_PIXEL = 4.0

_LIVE = weakref.WeakSet()


class ViewportSession:
    """Persistent state of one viewport: native RestirSession + export cache (GPU-free).

    update(depsgraph, view) syncs the scene (incrementally) and the settings; set_view(view)
    the camera. Neither touches the native session: changes are applied right before the next
    frame starts, a view change as the session's camera (no new Scene), a scene edit as a new
    native Scene that reuses every unchanged mesh's BVH, textures and world map (SceneAssets),
    settings as set_params. render_frame() renders one frame
    synchronously (tests, scripts); start_frame()/poll() run it on a worker thread (view_draw).
    pixels() is a snapshot of the accumulated image after the last finished frame (float32
    RGBA, scene-linear, premultiplied, row 0 = bottom).

    Any change resets the accumulation. Camera moves and settings changes keep the temporal
    history (the native session reprojects through motion vectors); scene edits reset it unless
    keep_history_on_edit (then lights and instances are matched by key inside the native
    session). A resolution change creates a new native session."""

    def __init__(self, max_frames=VIEWPORT_MAX_FRAMES, keep_history_on_edit=KEEP_HISTORY_ON_EDIT):
        self.max_frames = int(max_frames)
        self.keep_history_on_edit = bool(keep_history_on_edit)
        self.counters = Counter()
        self.timings = {}
        self.cache = ExportCache(self.counters)
        self.session = None
        self.view = None
        self.params = None
        self.navigation_params = None  # params of passes while the view moves (None: self.params)
        self.navigating = False     # the last pass started used navigation_params
        self.warnings = Warnings()
        self._support_key = None    # (scene, view layer) the warnings are recorded under
        self.film_exposure = 1.0    # Cycles' film exposure, applied to every snapshot
        self.last_stats = {}
        self.error = None
        self.us_per_pixel = None    # measured frame cost (running mean), for the scale choice
        self.scale = 1
        self.region_view = None     # full-resolution view of the region (view_draw)
        self.display_version = 0    # increments with every new pixels() snapshot
        self.draw_size = None       # region pixels the current view's image covers
        self.display_size = None    # (w, h) of the pixels() snapshot ...
        self.display_draw_size = None  # ... and the region pixels it covers
        self._frame_draw_size = None
        self._params_sig = None
        self._scene_data = None     # SceneData of the last sync (camera filled at build time)
        self._scene_sig = None
        self._native_scene = None   # kept alive while the session renders it
        self._assets = native.SceneAssets()  # what the next native Scene reuses
        self._pending_scene = False
        self._pending_camera = False
        self._pending_params = False
        self._pending_resize = False
        self._pending_history_reset = False
        self._synced = False
        self._display = None
        self._worker = None
        # Viewport denoising (scene.restir.use_viewport_denoising): the pass count from which
        # snapshots are denoised (None = off), the OIDN filter (used on the worker thread only)
        # and the last denoiser error (the raw image is shown then).
        self.denoise_start = None
        self._denoiser = None
        self._aux = None            # DenoisingDataAverage of the current accumulation
        self._aux_last = 0          # the accumulated pass count when it was last added to
        self.denoise_error = None
        _LIVE.add(self)

    # -- inputs (never touch the native session) -------------------------------------------------
    def update(self, depsgraph, view=None, changes=None):
        """Sync with the evaluated depsgraph. changes: Changes (e.g. from UpdateRecorder); None
        reads depsgraph.updates (inside view_update). Returns True if anything changed."""
        t0 = time.perf_counter()
        scene = depsgraph.scene_eval
        if changes is None:
            changes = collect_changes(depsgraph)
        full = not self._synced
        self.cache.begin(changes, full=full)
        sd = SceneData(width=1, height=1)
        sd.world, sd.world_map, sd.world_camera = export_world_split(scene.world, sd.warnings)
        collect_objects(depsgraph, sd, cache=self.cache)
        self.counters["light_conversions"] += len(sd.lights)
        self.counters["syncs"] += 1
        sig = _scene_signature(sd, self.cache)
        self.cache.sweep()
        self._synced = True
        self.warnings = sd.warnings
        self._support_key = (scene.name, depsgraph.view_layer.name)
        support.record(scene.name, support.VIEWPORT, self.warnings, view_layer=self._support_key[1])
        changed = sig != self._scene_sig
        if changed:
            self._scene_sig = sig
            self._scene_data = sd
            self._pending_scene = True
            self.counters["scene_changes"] += 1
            if self.session is not None and not self.keep_history_on_edit:
                self._pending_history_reset = True
        self.timings["ms_sync"] = 1e3 * (time.perf_counter() - t0)
        # Settings from the original scene: a script assigning scene.restir.* does not tag the
        # depsgraph, so scene_eval keeps stale values (verified in bpy 5.0.1; UI edits do tag).
        # For the viewport's (active) depsgraph, animated values are flushed to the original.
        changed |= self._update_params(depsgraph.scene)
        if view is not None:
            changed |= self.set_view(view)
        return changed

    def _update_params(self, scene):
        rd = scene.render

        def params_of(settings):
            return native.restir_params(settings, seed=scene.restir.seed, threads=_render_threads(scene),
                                        filter_width=float(rd.filter_size),
                                        film_transparent=bool(rd.film_transparent),
                                        filter_type=pixel_filter_type(scene))

        p = params_of(scene.restir)
        # Film exposure scales the accumulated image (_finished); a change restarts it like any
        # other setting, so the next snapshot has the new value.
        exposure = film_exposure(scene)
        s = scene.restir
        denoise = int(s.viewport_denoising_start_frame) if s.use_viewport_denoising else None
        # Navigation (scene.restir.viewport_navigation): the settings of passes while the view moves.
        nav = None
        if s.viewport_navigation == "FAST" and s.render_mode != "REFERENCE":
            nav = params_of(operators.SettingsOverlay(s, operators.NAVIGATION_OVERRIDES))
        # A denoise change restarts the accumulation too, so the next snapshot shows it.
        sig = (_params_signature(p), None if nav is None else _params_signature(nav), exposure, denoise)
        if sig == self._params_sig:
            return False
        self._params_sig = sig
        self.film_exposure = exposure
        self.denoise_start = denoise
        self.params = p
        self.navigation_params = nav
        self._pending_params = True
        return True

    def set_view(self, view):
        """New viewport camera or size. Returns True if it differs from the current one."""
        if view == self.view:
            return False
        if self.view is not None and view.size != self.view.size:
            self._pending_resize = True  # new resolution: new native session
        self.view = view
        self._pending_camera = True
        self.counters["view_changes"] += 1
        return True

    def set_region_view(self, full_view, pixel_size=1):
        """view_draw's entry: the region's full-resolution view. Picks the resolution scale:
        after a change, the finest scale >= pixel_size whose estimated frame time fits
        FRAME_BUDGET_MS; while nothing changes, the scale is halved every REFINE_AFTER_FRAMES
        accumulated frames down to pixel_size. Returns (draw_w, draw_h)."""
        ps = max(1, int(pixel_size))
        if full_view != self.region_view or self.scale < ps:
            resized = self.region_view is None or full_view.size != self.region_view.size
            self.region_view = full_view
            # Navigation keeps the scale (and with it the session and its history) unless the
            # frame would clearly exceed the budget; a resize picks the scale afresh.
            if resized or self.scale < ps or \
                    self.estimate_ms(full_view.width, full_view.height, self.scale) > \
                    2.0 * FRAME_BUDGET_MS:
                self.scale = self.budget_scale(full_view.width, full_view.height, ps)
        elif self.scale > ps and not self.pending and \
                self.accumulated_frames >= REFINE_AFTER_FRAMES:
            self.scale = max(ps, self.scale // 2)
            self.counters["refinements"] += 1
        view, dw, dh = scaled_view(full_view, self.scale)
        self.set_view(view)
        self.draw_size = (dw, dh)
        return dw, dh

    def estimate_ms(self, width, height, scale):
        us = self.us_per_pixel if self.us_per_pixel is not None else INITIAL_US_PER_PIXEL
        return 1e-3 * us * (-(-width // scale)) * (-(-height // scale))

    def budget_scale(self, width, height, pixel_size=1):
        s = max(1, int(pixel_size))
        while s < MAX_SCALE and self.estimate_ms(width, height, s) > FRAME_BUDGET_MS:
            s += 1
        return s

    # -- state ------------------------------------------------------------------------------------
    @property
    def ready(self):
        return self._scene_data is not None and self.view is not None and self.params is not None

    @property
    def busy(self):
        return self._worker is not None

    @property
    def pending(self):
        return self._pending_scene or self._pending_camera or self._pending_params or \
            self._pending_resize

    @property
    def accumulated_frames(self):
        return 0 if self.session is None else int(self.session.accumulated_frames)

    @property
    def converged(self):
        return self.session is not None and not self.pending and not self.busy and \
            self.accumulated_frames >= self.max_frames

    # -- native side (only while no frame is running) -----------------------------------------------
    def _apply_pending(self):
        assert self._worker is None
        if self._pending_resize:
            self.session = None
            self._pending_resize = False
        new_session = self.session is None
        if new_session:
            self.session = native.restir_session(self.view.width, self.view.height, self.params)
            self.counters["sessions"] += 1
            self._pending_params = False
            self._pending_scene = True
            self._pending_camera = True
            self._pending_history_reset = False
            self.navigating = False
        # While the view moves (a camera change since the last pass, not the first pass of a
        # session) passes use navigation_params; the first pass without one returns to the scene's
        # settings and restarts the accumulation, so no navigation pass is averaged into the still.
        # The temporal history is kept both ways, as for a camera move.
        navigate = self.navigation_params is not None and self._pending_camera and not new_session
        if self._pending_params or navigate != self.navigating:
            self.session.set_params(self.navigation_params if navigate else self.params)
            if self._pending_params:
                self.counters["param_updates"] += 1
            if navigate != self.navigating:
                self.counters["navigation_switches"] += 1
            self.navigating = navigate
            self._pending_params = False
            self.session.reset_accumulation()
        if self._pending_camera:
            # Navigation: only the session's camera changes (the Scene and its BVH stay).
            self.session.set_camera(native.native_camera(self.view.camera_data()))
            self.counters["camera_updates"] += 1
            self._pending_camera = False
            self.session.reset_accumulation()
        if self._pending_scene:
            t0 = time.perf_counter()
            sd = self._scene_data
            sd.width, sd.height = self.view.width, self.view.height
            sd.camera = None  # the session's (set_camera above)
            nscene, report = native.build_native_scene(sd, self._assets)
            self.timings["ms_build"] = 1e3 * (time.perf_counter() - t0)
            self.counters["scene_builds"] += 1
            if report.get("warnings"):
                self.warnings.extend(report["warnings"])
                if self._support_key is not None:
                    support.record(self._support_key[0], support.VIEWPORT, self.warnings,
                                   view_layer=self._support_key[1])
            self.session.set_scene(nscene)
            self._native_scene = nscene
            self._pending_scene = False
            if self._pending_history_reset:
                self.session.reset_history()
                self.counters["history_resets"] += 1
                self._pending_history_reset = False
            self.session.reset_accumulation()

    def start_frame(self):
        """Apply pending changes and start one frame on the worker thread. False when a frame
        is already running, nothing is to be done, or the session is not ready."""
        if self._worker is not None or not self.ready:
            return False
        self._apply_pending()
        if self.accumulated_frames >= self.max_frames:
            return False
        self._frame_draw_size = self.draw_size or self.view.size
        post = None
        if self.denoise_start is not None:
            start = self.denoise_start
            post = lambda session: self._denoise(session, start)  # noqa: E731
        self._worker = _FrameWorker(self.session, post)
        return True

    def _denoise(self, session, start):
        """Worker thread: the accumulated image denoised with the albedo and normal averaged over
        the same passes (utils.DenoisingDataAverage; Blender's OIDN, HDR, oidn.Denoiser), or
        None before `start` passes."""
        t0 = time.perf_counter()
        n = int(session.accumulated_frames)
        w, h = int(session.width), int(session.height)
        if self._aux is None or self._aux.pixels != w * h:
            self._aux = DenoisingDataAverage(w * h)
            self._aux_last = 0
        if n != self._aux_last + 1:
            # A new accumulation (or a pass this worker did not see): start the sums afresh.
            self._aux.reset()
        self._aux.add(session)
        self._aux_last = n
        if n < start:
            return None
        rgba = np.zeros(w * h * 4, dtype=np.float32)
        albedo = np.zeros(w * h * 3, dtype=np.float32)
        normal = np.zeros(w * h * 3, dtype=np.float32)
        session.read_accumulated(rgba)
        self._aux.read_albedo(albedo)
        self._aux.read_normal(normal)
        if self._denoiser is None:
            self._denoiser = oidn.Denoiser()
        out = self._denoiser.denoise(rgba, albedo, normal, w, h)
        self.timings["ms_denoise"] = 1e3 * (time.perf_counter() - t0)
        return out

    def poll(self, timeout=0.0):
        """Stats of the running frame once it has finished (None while it runs or if none)."""
        if self._worker is None:
            return None
        stats = self._worker.result(timeout)
        if stats is None:
            return None
        box, self._worker = self._worker.box, None
        if "post_error" in box:
            self.denoise_error = f"Viewport denoising failed: {box['post_error']}"
            print(f"RESTIR: {self.denoise_error}")
        elif box.get("post") is not None:
            self.denoise_error = None
        return self._finished(stats, box.get("post"))

    def render_frame(self):
        """Apply pending changes and render one frame (blocking, off the main thread). Returns
        the frame stats (plus accumulated_frames, ms_build, ms_sync), or None when nothing is to
        be done."""
        if self._worker is not None:
            self.poll(timeout=None)
        if not self.start_frame():
            return None
        return self.poll(timeout=None)

    def _finished(self, stats, denoised=None):
        self.counters["frames"] += 1
        if stats.get("cancelled"):
            return None
        if self.session.frame_index > 1:  # a session's first frame pays allocation, skip it
            px = max(1, self.session.width * self.session.height)
            ms = float(stats.get("ms_total", 0.0))
            if denoised is not None:  # the denoiser's time counts in the resolution choice too
                ms += float(self.timings.get("ms_denoise", 0.0))
            us = 1e3 * ms / px
            self.us_per_pixel = us if self.us_per_pixel is None else \
                0.5 * (self.us_per_pixel + us)
        stats["accumulated_frames"] = self.accumulated_frames
        stats["ms_build"] = self.timings.get("ms_build", 0.0)
        stats["ms_sync"] = self.timings.get("ms_sync", 0.0)
        self.last_stats = stats
        n = self.session.width * self.session.height * 4
        if denoised is not None and denoised.size == n:
            self._display = denoised
            self.counters["denoised_frames"] += 1
        else:
            denoised = None
            if self._display is None or self._display.size != n:
                self._display = np.zeros(n, dtype=np.float32)
            self.session.read_accumulated(self._display)
        stats["denoised"] = denoised is not None
        apply_film_exposure(self._display, self.film_exposure)
        self.display_size = (self.session.width, self.session.height)
        self.display_draw_size = self._frame_draw_size
        self.display_version += 1
        return stats

    def pixels(self):
        """Snapshot of the accumulated image after the last finished frame, float32 [H*W*4]
        RGBA, scene-linear premultiplied, row 0 = bottom; None before the first frame. Its size
        is display_size (it can lag behind view after a resize)."""
        return self._display

    def cancel(self):
        """Stop a running frame (partial frame dropped, native history restarts) and wait."""
        w = self._worker
        if w is not None:
            w.session.cancel()
            w.thread.join()
            self._worker = None

    def free(self):
        self.cancel()
        self.session = None
        self._native_scene = None
        self._assets = native.SceneAssets()
        self._display = None
        if self._denoiser is not None:
            self._denoiser.close()
            self._denoiser = None

    def __del__(self):
        # The engine (and with it this object) went away mid-frame: let the frame end early; the
        # worker holds its own reference to the native session until it returns.
        w = getattr(self, "_worker", None)
        if w is not None:
            try:
                w.session.cancel()
            except Exception:  # noqa: BLE001 - interpreter shutdown
                pass


@atexit.register
def _shutdown():
    # Join worker threads before the interpreter goes away (docs/robustness-notes.md, Shutdown).
    for vs in list(_LIVE):
        vs.cancel()


def display_pixels(rgba):
    """Pixels safe for an RGBA16F texture: finite, and clamped to the half-float maximum."""
    np.nan_to_num(rgba, copy=False, nan=0.0, posinf=HALF_MAX, neginf=0.0)
    np.clip(rgba, 0.0, HALF_MAX, out=rgba)
    return rgba


# ---- Engine layer (view_update / view_draw) ----------------------------------------------------------

_ATTR = "_restir_viewport"


def session_of(engine, create=True):
    vs = getattr(engine, _ATTR, None)
    if vs is None and create:
        vs = ViewportSession()
        setattr(engine, _ATTR, vs)
    return vs


def _pixel_size(engine, scene):
    try:
        return max(1, int(engine.get_preview_pixel_size(scene)))
    except Exception:  # noqa: BLE001 - fake engines in tests
        return 1


def _status(engine, text):
    try:
        engine.update_stats("", text)
    except Exception:  # noqa: BLE001
        pass


def _report_error(engine, vs, exc):
    msg = f"RESTIR viewport: {type(exc).__name__}: {exc}"
    if getattr(vs, "error", None) != msg:
        traceback.print_exc()
    vs.error = msg
    _status(engine, msg)


def view_update(engine, context, depsgraph):
    """RenderEngine.view_update: sync the scene from depsgraph.updates (main thread). The
    native session is only touched when the next frame starts (view_draw)."""
    vs = session_of(engine)
    try:
        vs.update(depsgraph)
        vs.error = None
    except Exception as exc:  # noqa: BLE001 - never raise into Blender's redraw loop
        _report_error(engine, vs, exc)


def view_draw(engine, context, depsgraph):
    """RenderEngine.view_draw: follow navigation (only view_draw sees it), collect a finished
    frame, start the next one, draw the newest pixels, and ask for another redraw while frames
    are running or accumulating. Never waits for a frame."""
    vs = session_of(engine)
    try:
        scene = depsgraph.scene
        vs.set_region_view(view_from_region(context), _pixel_size(engine, scene))
        if vs._scene_data is None:  # view_draw before any view_update (should not happen)
            vs.update(depsgraph)
        stats = vs.poll()
        vs.start_frame()
        rgba = vs.pixels()
        if stats is not None:
            w, h = vs.display_size
            denoised = " | Denoised" if stats.get("denoised") else ""
            if vs.denoise_error:
                denoised = f" | {vs.denoise_error}"
            _status(engine, f"Pass {stats['accumulated_frames']}/{vs.max_frames} | "
                            f"{w}x{h} | {stats.get('ms_total', 0.0):.0f} ms/pass{denoised}")
        if rgba is not None:
            if stats is not None:
                display_pixels(rgba)  # once per snapshot, in place
            _draw_texture(engine, vs, scene, rgba, *vs.display_size, *vs.display_draw_size)
        vs.error = None
        if vs.busy or not vs.converged:
            engine.tag_redraw()
    except Exception as exc:  # noqa: BLE001 - never raise into Blender's redraw loop
        _report_error(engine, vs, exc)


def _draw_texture(engine, vs, scene, rgba, w, h, draw_w, draw_h):
    """Upload scene-linear premultiplied RGBA as RGBA16F (once per snapshot) and draw it over
    the region from its bottom-left corner (GPU only: not testable headlessly; §1.6)."""
    if bpy.app.background:
        return
    import gpu
    from gpu_extras.presets import draw_texture_2d
    cached = getattr(vs, "_texture", None)
    if cached is None or cached[0] != vs.display_version:
        buf = gpu.types.Buffer("FLOAT", w * h * 4, rgba)
        cached = (vs.display_version, gpu.types.GPUTexture((w, h), format="RGBA16F", data=buf))
        vs._texture = cached
    gpu.state.blend_set("ALPHA_PREMULT")
    engine.bind_display_space_shader(scene)
    draw_texture_2d(cached[1], (0, 0), draw_w, draw_h)
    engine.unbind_display_space_shader()
    gpu.state.blend_set("NONE")
