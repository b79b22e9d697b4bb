# The add-on as a Blender extension: manifest validates, the zip installs headless and renders
# under its bl_ext.* package name (relative imports only).
import shutil
import subprocess
import textwrap

import bpy

from restir_test_helpers import PYTHON, ROOT, requires_native, run_subprocess

BLENDER_EXT = (ROOT / ".venv/lib/python3.11/site-packages/bpy" / bpy.app.version_string[:3] /
               "scripts/addons_core/bl_pkg/cli/blender_ext.py")


def _build(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(ROOT / "restir_addon", src, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "blender_manifest.toml", src / "blender_manifest.toml")
    out = tmp_path / "dist"
    out.mkdir()
    for cmd in (["validate", str(src)],
                ["build", "--source-dir", str(src), "--output-dir", str(out)]):
        proc = subprocess.run([PYTHON, str(BLENDER_EXT), *cmd], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    return out / "restir-0.1.0.zip"


@requires_native
def test_extension_zip_installs_and_renders(tmp_path):
    assert BLENDER_EXT.exists()
    zip_path = _build(tmp_path)
    exr = tmp_path / "ext.exr"
    proc = run_subprocess(textwrap.dedent(f"""
        import os, tempfile
        os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp()
        import bpy, sys, addon_utils
        r = bpy.ops.extensions.package_install_files(
            filepath={str(zip_path)!r}, repo="user_default", enable_on_install=True)
        assert r == {{"FINISHED"}}, r
        assert "bl_ext.user_default.restir.engine" in sys.modules
        assert "restir_addon" not in sys.modules
        bpy.ops.wm.read_homefile(use_empty=True)
        from restir_test_helpers import *
        sc = bpy.context.scene
        black_world(); add_plane(material=diffuse_material()); add_light(kind="SUN", energy=1.0)
        add_camera(location=(0, 0, 1), ortho_scale=0.05)
        setup_render(sc, 8, 8, samples=4, path={str(exr)!r})
        bpy.ops.render.render(write_still=True)
        print("MEAN", float(read_exr({str(exr)!r})["RGBA"][..., 0].mean()))
        # The shipped quality presets are found inside the installed extension and work there.
        fast = bpy.utils.preset_find("Fast", "restir/quality")
        assert fast and "restir_addon" not in fast, fast
        bpy.ops.script.execute_preset(filepath=fast, menu_idname="RESTIR_PT_quality_presets")
        assert sc.restir.checkerboard == "BLACK" and sc.restir.initial.num_brdf_samples == 0
        addon_utils.disable("bl_ext.user_default.restir")
        assert not hasattr(bpy.types.Scene, "restir")
        addon_utils.enable("bl_ext.user_default.restir")
        assert hasattr(bpy.types.Scene, "restir")
        print("OK")
    """))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert "OK" in proc.stdout
    mean = float(proc.stdout.split("MEAN")[1].split()[0])
    assert abs(mean - 1 / 3.141592653589793) < 0.01
