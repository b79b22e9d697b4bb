# The installable extension as users get it: tools/build_extension.sh bundles the native core as a
# cp311 linux-x64 wheel; Blender's validator accepts the zip; installing it through bpy's extension
# API, in a Python that can NOT see the developer's build of _restir_native, installs the bundled
# wheel, enables the add-on and renders.
import os
import subprocess
import sys
import tempfile
import textwrap
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def extension_zip():
    proc = subprocess.run(["bash", str(ROOT / "tools/build_extension.sh")], capture_output=True, text=True,
                          timeout=900, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    zips = sorted((ROOT / "dist").glob("restir-*.zip"))
    assert zips, "no zip built"
    return zips[-1]


def test_zip_bundles_the_native_wheel(extension_zip):
    names = zipfile.ZipFile(extension_zip).namelist()
    wheels = [n for n in names if n.startswith("wheels/") and n.endswith(".whl")]
    assert len(wheels) == 1 and "cp311-cp311-linux_x86_64" in wheels[0], names
    manifest = zipfile.ZipFile(extension_zip).read("blender_manifest.toml").decode()
    assert wheels[0].split("/")[-1] in manifest
    assert "__init__.py" in names and "engine.py" in names


def test_zip_installs_with_its_own_wheel_and_renders(extension_zip, tmp_path):
    # A site directory holding everything of the venv except _restir_native, so the only native core
    # the subprocess can import is the one Blender installs from the zip.
    site = Path(next(p for p in sys.path if p.endswith("site-packages") and (Path(p) / "bpy").exists()))
    shadow = tmp_path / "site"
    shadow.mkdir()
    for entry in site.iterdir():
        if entry.name.startswith(("_restir_native", "restir_native")):
            continue
        (shadow / entry.name).symlink_to(entry)
    user = tmp_path / "user"
    out = tmp_path / "ext.exr"
    code = textwrap.dedent(f"""
        import sys
        sys.path = [p for p in sys.path if "site-packages" not in p] + [{str(shadow)!r}]
        try:
            import _restir_native
            raise SystemExit("developer build still visible: " + _restir_native.__file__)
        except ImportError:
            pass
        import bpy
        r = bpy.ops.extensions.package_install_files(filepath={str(extension_zip)!r}, repo="user_default",
                                                     enable_on_install=True)
        assert r == {{"FINISHED"}}, r
        import _restir_native as rn
        print("NATIVE", rn.__file__)
        assert {str(user)!r} in rn.__file__, rn.__file__
        bpy.ops.wm.read_homefile(use_empty=True)
        sc = bpy.context.scene
        sc.render.engine = "RESTIR"
        assert sc.render.engine == "RESTIR"
        me = bpy.data.meshes.new("p")
        me.from_pydata([(-5, -5, 0), (5, -5, 0), (5, 5, 0), (-5, 5, 0)], [], [(0, 1, 2, 3)])
        ob = bpy.data.objects.new("p", me); sc.collection.objects.link(ob)
        ld = bpy.data.lights.new("sun", "SUN"); ld.energy = 1.0
        lo = bpy.data.objects.new("sun", ld); sc.collection.objects.link(lo)
        cd = bpy.data.cameras.new("c"); cd.type = "ORTHO"; cd.ortho_scale = 0.1
        co = bpy.data.objects.new("c", cd); co.location = (0, 0, 1); sc.collection.objects.link(co)
        sc.camera = co
        w = bpy.data.worlds.new("w"); w.node_tree.nodes["Background"].inputs["Color"].default_value = (0, 0, 0, 1)
        sc.world = w
        sc.render.resolution_x = sc.render.resolution_y = 8
        sc.render.resolution_percentage = 100
        sc.restir.frames = 2
        sc.render.image_settings.file_format = "OPEN_EXR"
        sc.render.filepath = {str(out)!r}
        bpy.ops.render.render(write_still=True)
        print("OK")
    """)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(user), PYTHONNOUSERSITE="1")
    proc = subprocess.run([sys.executable, "-S", "-c", code], capture_output=True, text=True, timeout=300,
                          env=env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "OK" in proc.stdout
    assert out.exists()
    import OpenEXR
    import numpy as np

    with OpenEXR.File(str(out)) as f:
        ch = f.channels()
        rgba = np.asarray((ch["RGBA"] if "RGBA" in ch else ch["RGB"]).pixels, np.float32)
    assert np.isfinite(rgba).all()
    # Sun of 1 W/m^2 straight down on a white-ish default (0.8) diffuse plane: 0.8 / pi.
    assert abs(float(rgba[..., 0].mean()) - 0.8 / np.pi) < 0.02, float(rgba[..., 0].mean())
