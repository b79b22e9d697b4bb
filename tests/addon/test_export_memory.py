# Memory estimate before any native allocation, against a fake /proc/meminfo: a render that does
# not fit is an ExportError with the sizes in its message (never the OOM killer).
import bpy
import numpy as np
import pytest

from restir_addon import native
from restir_addon.export import ExportError, SceneData
from restir_addon.export import depsgraph as dg_mod
from restir_addon.export import memory
from restir_addon.export.data import InstanceData, MaterialData, MeshData
from restir_test_helpers import (add_camera, add_light, add_plane, black_world, diffuse_material,
                                 export, requires_native, setup_render)

GB = 10 ** 9


@pytest.fixture
def meminfo(tmp_path, monkeypatch):
    """fake(available_bytes) writes a /proc/meminfo with that MemAvailable and points at it."""
    path = tmp_path / "meminfo"

    def fake(available):
        path.write_text("MemTotal:       32000000 kB\nMemFree:         1000000 kB\n"
                        f"MemAvailable:   {available // 1024} kB\nBuffers:           1000 kB\n")
        return available // 1024 * 1024

    monkeypatch.setattr(memory, "MEMINFO_PATH", str(path))
    return fake


def test_mem_available_parses_meminfo(meminfo, tmp_path):
    expected = meminfo(5 * GB)
    assert memory.mem_available() == expected
    assert memory.mem_available(str(tmp_path / "missing")) is None
    (tmp_path / "nomem").write_text("MemTotal: 1 kB\n")
    assert memory.mem_available(str(tmp_path / "nomem")) is None


def test_real_meminfo_is_read():
    # On Linux the check is live (where /proc is absent it is skipped by design).
    avail = memory.mem_available("/proc/meminfo")
    assert avail is None or avail > 0


def test_pixel_estimate_counts_the_session_buffers():
    # 10000^2 ReSTIR: 459 B/pixel in the session + 44 read-back + 56 in Blender's result.
    est = memory.estimate_pixels(10000, 10000, "RESTIR")
    assert memory.SESSION_BYTES_PER_PIXEL == 459
    assert est.total == 10 ** 8 * (459 + 44 + 56)
    ref = memory.estimate_pixels(10000, 10000, "REFERENCE")
    assert ref.total == 10 ** 8 * (48 + 44 + 56)


def test_10000_squared_is_refused_before_the_export(scene, meminfo, monkeypatch):
    add_camera()
    add_plane()
    meminfo(16 * GB)
    walked = []
    monkeypatch.setattr(dg_mod, "_collect", lambda *a: walked.append(1))
    with pytest.raises(ExportError) as err:
        export(10000, 10000)
    msg = str(err.value)
    assert msg.startswith("Not enough memory for a 10000x10000 render: it needs about 55.9 GB")
    assert "ReSTIR buffers (459 B/pixel) 45.9 GB" in msg and "16.0 GB is available" in msg
    assert not walked  # refused before any object was exported


def test_fitting_render_passes_and_near_limit_warns(scene, meminfo):
    add_camera()
    add_plane()
    scene.restir.presampling.local_light_sampling = "POWER_TILES"
    add_light("POINT")  # a local light: the light tiles (22 MB) count
    small = export(64, 48)  # the real machine
    assert not any("memory" in w for w in small.warnings)
    need = memory.check_render_memory(small, scene.restir, available=10 ** 15).total
    assert need > 22 * 10 ** 6
    meminfo(int(need / 0.9))  # 90 % of what is available: goes ahead, with a warning
    sd = export(64, 48)
    assert any("available memory" in w for w in sd.warnings)
    meminfo(need - 4096)  # the pixels fit (checked first), pixels + scene + tiles do not
    with pytest.raises(ExportError, match="Not enough memory for this 64x48 render"):
        export(64, 48)


def test_tile_maxima_are_refused(scene, meminfo):
    # tile_count 4096 x tile_size 65536 light tiles: 45 GB in one allocation in the core.
    add_camera()
    sun = add_light("SUN")
    meminfo(24 * GB)
    pre = scene.restir.presampling
    pre.local_light_sampling = "POWER_TILES"
    pre.tile_count, pre.tile_size = 4096, 65536
    export(8, 8)  # a sun is not a local light: the core builds no tiles
    add_light("POINT")
    with pytest.raises(ExportError, match=r"this 8x8 render: .*light tiles 45\.1 GB"):
        export(8, 8)
    assert sun
    pre.local_light_sampling = "POWER"
    scene.update_tag()  # script edits of scene.restir do not reach scene_eval untagged
    export(8, 8)  # no tiles without power tiles
    pre.local_light_sampling = "POWER_TILES"
    scene.restir.render_mode = "REFERENCE"
    scene.update_tag()
    export(8, 8)  # Reference mode builds no tiles either


def _mesh(tris, emissive_slot=None, corners=False):
    idx = np.arange(tris * 3, dtype=np.int32).reshape(tris, 3)
    pos = np.zeros((tris * 3, 3), np.float32)
    mi = None if emissive_slot is None else (np.arange(tris) % 2).astype(np.int32)
    cn = np.zeros((tris * 3, 3), np.float32) if corners else None
    return MeshData("m", pos, idx, cn, None, mi, num_slots=1 if mi is None else 2)


def test_scene_estimate_counts_meshes_once_and_emitters_per_instance():
    sd = SceneData(width=1, height=1)
    sd.materials = [MaterialData("diffuse"), MaterialData("lamp", kind="EMISSION",
                                                          emission=(1, 1, 1))]
    sd.meshes = [_mesh(1000, emissive_slot=1, corners=True)]
    eye = np.eye(4, dtype=np.float32)
    sd.instances = [InstanceData(f"i{k}", 0, eye, [0, 1], k) for k in range(3)]
    est = memory.estimate_scene(sd)
    tri = 1000 * (memory.TRIANGLE_BYTES + memory.CORNER_NORMAL_BYTES
                  + memory.MATERIAL_INDEX_BYTES) + 3000 * memory.VERTEX_BYTES
    assert est.parts["triangles"] == tri  # one BLAS for the three instances
    # Half the triangles use the emissive slot, in each of the three instances.
    assert est.parts["lights"] == 3 * 500 * memory.EMISSIVE_TRIANGLE_LIGHT_BYTES


@requires_native
def test_f12_refused_with_a_report_and_no_session(scene, tmp_path, meminfo, monkeypatch):
    black_world()
    add_plane(material=diffuse_material())
    add_light(kind="SUN", energy=1.0)
    add_camera(location=(0, 0, 1), ortho_scale=0.05)
    setup_render(scene, 256, 256, samples=1, path=tmp_path / "img.exr")
    meminfo(10 ** 7)  # 10 MB: 256^2 x 535 B = 35 MB does not fit
    made = []
    monkeypatch.setattr(native, "restir_session", lambda *a, **k: made.append(1))
    monkeypatch.setattr(native, "build_native_scene", lambda *a, **k: made.append(1))
    with pytest.raises(RuntimeError, match=r"RESTIR: Not enough memory for a 256x256 render: "
                                           r"it needs about 36\.6 MB"):
        bpy.ops.render.render(write_still=True)
    assert not made


def test_light_cells_are_counted_and_capped(scene):
    # Cells mode (the default): 8 bytes per kept light per cell plus the cell, at most 2^22 kept
    # lights over all cells (the core's k_max_cell_entries).
    pre = scene.restir.presampling
    assert pre.local_light_sampling == "CELLS"
    small = memory.estimate_tiles(scene.restir, None, 64, 48)  # 4 x 3 cells of 16 px
    assert small.total == 12 * (512 * memory.CELL_ENTRY_BYTES + memory.CELL_BYTES)
    pre.cell_size, pre.cell_max_lights = 1, 4096
    big = memory.estimate_tiles(scene.restir, None, 3840, 2160)
    assert big.total == memory.CELL_MAX_ENTRIES * memory.CELL_ENTRY_BYTES + 3840 * 2160 * memory.CELL_BYTES
    pre.local_light_sampling = "POWER"
    assert memory.estimate_tiles(scene.restir, None, 64, 48).total == 0
