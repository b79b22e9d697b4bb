# Memory estimate of a render before anything native is allocated, checked against the machine's
# available memory (/proc/meminfo MemAvailable), so that a 10000x10000 ReSTIR render is refused
# with a message instead of ending in the OOM killer.
#
# Per-pixel figures count the buffers the core allocates in its constructors (sizeof from the
# current headers, compiled and printed: Vec3 12, Vec2 8, Reservoir 28, session G-buffer pixel 108,
# LightDesc 160 bytes); per-triangle and per-light figures are RSS growth measured while
# building native scenes (1M-4M triangles, 1e5-3e5 lights) and rounded up.
from dataclasses import dataclass, field
from typing import Dict, Optional

import numpy as np

from .data import ExportError

MEMINFO_PATH = "/proc/meminfo"

# RestirSession (render/restir_session.h), bytes per pixel:
SESSION_BUFFERS = {
    "G-buffers, this and previous frame (2 x 120)": 240,
    "emission, albedo, normal (3 x Vec3)": 36,
    "reservoirs: initial, spatial, previous, next (4 x 28)": 112,
    "last frame RGBA float + accumulated RGBA double": 16 + 32,
    "alpha, depth, previous depth, motion": 4 + 4 + 4 + 8,
    "lamp seen (2), reused-history flag": 3,
}
SESSION_BYTES_PER_PIXEL = sum(SESSION_BUFFERS.values())  # 459
# ReferenceRenderer's Film (render/film.h): RGBA, depth, normal, albedo floats + a sample count.
FILM_BYTES_PER_PIXEL = 16 + 4 + 12 + 12 + 4
# The engine's readback buffers (float32 Combined 4, Depth 1, Normal 3, Albedo 3) and Blender's
# own render result passes (Combined, Depth, Normal, Denoising Normal/Albedo: 14 floats).
PASS_BYTES_PER_PIXEL = 11 * 4
BLENDER_RESULT_BYTES_PER_PIXEL = 14 * 4
# Light tiles (presample_tiles): per slot a light index, an inverse pmf and a LightDesc copy.
TILE_SLOT_BYTES = 4 + 4 + 160
# Light cells (render/light_cells.h): per kept light an index and a float CDF entry, all cells
# together at most 2^22 of them; per cell its LightCells::Cell (~240 B).
CELL_ENTRY_BYTES = 4 + 4
CELL_MAX_ENTRIES = 1 << 22
CELL_BYTES = 240

# Native scene (measured, rounded up): a triangle with its BVH share and index/vertex copies;
# corner normals and UVs; an emissive triangle's light; an analytic light with its Embree shape,
# power distribution, key maps and the session's per-light tables.
TRIANGLE_BYTES = 128
VERTEX_BYTES = 12
CORNER_NORMAL_BYTES = 36
CORNER_UV_BYTES = 24
MATERIAL_INDEX_BYTES = 4
EMISSIVE_TRIANGLE_LIGHT_BYTES = 256
LIGHT_BYTES = 600
INSTANCE_BYTES = 256

# Above this share of the available memory the render goes ahead with a warning.
WARN_FRACTION = 0.75


def _pow2_floor(v, hi):
    v = max(1, min(int(v), hi))
    return 1 << (v.bit_length() - 1)


@dataclass
class MemoryEstimate:
    parts: Dict[str, int] = field(default_factory=dict)  # label -> bytes

    @property
    def total(self):
        return sum(self.parts.values())

    def add(self, label, nbytes):
        if nbytes > 0:
            self.parts[label] = self.parts.get(label, 0) + int(nbytes)

    def describe(self, limit=3):
        big = sorted(self.parts.items(), key=lambda kv: -kv[1])[:limit]
        return ", ".join(f"{label} {format_bytes(b)}" for label, b in big)


def format_bytes(n):
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{int(n)} B"


def mem_available(path=None):
    """MemAvailable of /proc/meminfo in bytes, or None where it cannot be read (not Linux)."""
    try:
        with open(path or MEMINFO_PATH) as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    value, unit = line.split()[1:3]
                    return int(value) * (1024 if unit.lower() == "kb" else 1)
    except (OSError, ValueError, IndexError):
        return None
    return None


def estimate_pixels(width, height, render_mode="RESTIR"):
    """Bytes of the per-pixel buffers of a width x height render in render_mode."""
    est = MemoryEstimate()
    n = int(width) * int(height)
    if render_mode == "REFERENCE":
        est.add(f"Reference film ({FILM_BYTES_PER_PIXEL} B/pixel)", n * FILM_BYTES_PER_PIXEL)
    else:
        est.add(f"ReSTIR buffers ({SESSION_BYTES_PER_PIXEL} B/pixel)",
                n * SESSION_BYTES_PER_PIXEL)
    est.add("pass read-back", n * PASS_BYTES_PER_PIXEL)
    est.add("Blender render result", n * BLENDER_RESULT_BYTES_PER_PIXEL)
    return est


def _emissive(md):
    return md.kind == "EMISSION" or any(float(c) > 0.0 for c in md.emission)


def estimate_scene(sd, est=None):
    """Adds the native scene's bytes for SceneData sd (meshes once, emitters per instance)."""
    est = est or MemoryEstimate()
    tri = vert = corner = 0
    slot_counts = []
    for md in sd.meshes:
        t = md.num_triangles
        tri += t
        vert += int(md.positions.shape[0])
        corner += t * ((CORNER_NORMAL_BYTES if md.corner_normals is not None else 0)
                       + (CORNER_UV_BYTES if md.corner_uvs is not None else 0)
                       + (MATERIAL_INDEX_BYTES if md.material_indices is not None else 0))
        if md.material_indices is None:
            slot_counts.append(np.array([t]))
        else:
            slot_counts.append(np.bincount(md.material_indices, minlength=md.num_slots))
    emissive = np.array([_emissive(m) for m in sd.materials], dtype=bool)
    emitters = 0
    for inst in sd.instances:
        counts = slot_counts[inst.mesh]
        mats = inst.materials[:len(counts)]
        emitters += int(sum(int(c) for c, m in zip(counts, mats) if emissive[m]))
    est.add("triangles", tri * TRIANGLE_BYTES + vert * VERTEX_BYTES + corner)
    # Image textures: their texels, copied once into the core (each image once).
    seen = {}
    for m in sd.materials:
        for name in ("base_color_tex", "roughness_tex", "metallic_tex"):
            slot = getattr(m, name, None)
            if slot is not None:
                seen[id(slot.texture)] = slot.texture.nbytes
    est.add("textures", sum(seen.values()))
    # World map: the core's RGB copy (12 bytes a texel) and its sampler CDFs (8 a cell, at most one
    # cell per texel); Python's own buffer is the export's, counted by nobody else either.
    wm = getattr(sd, "world_map", None)
    if wm is not None:
        est.add("world map", int(wm.pixels.shape[0]) * int(wm.pixels.shape[1]) * (12 + 8))
    est.add("instances", len(sd.instances) * INSTANCE_BYTES)
    est.add("lights", len(sd.lights) * LIGHT_BYTES + emitters * EMISSIVE_TRIANGLE_LIGHT_BYTES)
    return est


def has_local_lights(sd):
    """Whether the core will build light tiles: it does for local lights only (not suns)."""
    if any(ld.type != "SUN" for ld in sd.lights):
        return True
    emissive = [_emissive(m) for m in sd.materials]
    return any(emissive[m] for inst in sd.instances for m in inst.materials)


def estimate_tiles(settings, est=None, width=0, height=0):
    """Adds the light tiles of ReSTIR's power-tile presampling (tile_count x tile_size slots) or the
    light cells of cells mode (for a width x height image), which the core allocates when the
    scene has local lights."""
    est = est or MemoryEstimate()
    pre = getattr(settings, "presampling", None)
    if pre is None or getattr(settings, "render_mode", "RESTIR") == "REFERENCE":
        return est
    mode = getattr(pre, "local_light_sampling", "CELLS")
    if mode == "CELLS" and width > 0 and height > 0:
        cs = max(1, int(getattr(pre, "cell_size", 16)))
        cells = -(-width // cs) * -(-height // cs)
        entries = min(cells * max(1, int(getattr(pre, "cell_max_lights", 512))), CELL_MAX_ENTRIES)
        est.add("light cells", entries * CELL_ENTRY_BYTES + cells * CELL_BYTES)
        return est
    if mode != "POWER_TILES":
        return est
    # The core floors both to powers of two (params.cpp sanitize_params).
    slots = _pow2_floor(pre.tile_count, 4096) * _pow2_floor(pre.tile_size, 1 << 16)
    est.add("light tiles", slots * TILE_SLOT_BYTES)
    return est


def check_memory(est, what, warnings=None, available=None):
    """ExportError when est exceeds the available memory; a warning above WARN_FRACTION.
    Does nothing where the available memory is unknown."""
    available = mem_available() if available is None else available
    if available is None:
        return
    need = est.total
    if need > available:
        raise ExportError(
            f"Not enough memory for {what}: it needs about {format_bytes(need)} "
            f"({est.describe()}) but only {format_bytes(available)} is available. "
            "Lower the resolution (or its %), or the light tile count/size")
    if warnings is not None and need > WARN_FRACTION * available:
        warnings.add(f"{what} needs about {format_bytes(need)} of the "
                     f"{format_bytes(available)} available memory", key="memory-high")


def check_render_memory(sd, settings, warnings=None, available=None):
    """Full estimate (pixels + scene + tiles) for SceneData sd; see check_memory."""
    mode = getattr(settings, "render_mode", "RESTIR")
    est = estimate_pixels(sd.width, sd.height, mode)
    estimate_scene(sd, est)
    if has_local_lights(sd):
        estimate_tiles(settings, est, sd.width, sd.height)
    check_memory(est, f"this {sd.width}x{sd.height} render", warnings, available)
    return est


def check_pixel_memory(width, height, settings, available: Optional[int] = None):
    """The per-pixel part alone, before the scene is exported (fails fast on a huge resolution)."""
    est = estimate_pixels(width, height, getattr(settings, "render_mode", "RESTIR"))
    check_memory(est, f"a {width}x{height} render", None, available)
    return est
