# The add-on as users get it: tools/build_extension.sh builds the zip (one build per test session,
# shared with test_extension_wheel.py), Blender's own validator accepts it, and it installs into a fresh
# user config, enables under its bl_ext.* package name (relative imports only) and renders.
import functools
import os
import subprocess
import sys
import textwrap
import tomllib
import zipfile

import bpy

from restir_test_helpers import PYTHON, ROOT, requires_native, run_subprocess

BLENDER_EXT = (ROOT / ".venv/lib/python3.11/site-packages/bpy" / bpy.app.version_string[:3] /
               "scripts/addons_core/bl_pkg/cli/blender_ext.py")
MANIFEST = tomllib.loads((ROOT / "blender_manifest.toml").read_text())


def _version(s):
    return tuple(int(x) for x in s.split("."))


@functools.lru_cache(maxsize=None)
def built_extension():
    """(zip path, build output) of tools/build_extension.sh, built once per session. The test run's
    own setup (make test) already ran tools/setup.sh, so the script skips it."""
    for old in (ROOT / "dist").glob("restir-*.zip"):
        old.unlink()
    proc = subprocess.run(["bash", str(ROOT / "tools/build_extension.sh")], capture_output=True, text=True,
                          timeout=1200, cwd=ROOT, env=dict(os.environ, RESTIR_SKIP_SETUP="1"))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    zips = sorted((ROOT / "dist").glob("restir-*.zip"))
    assert len(zips) == 1, zips
    return zips[0], proc.stdout


def test_manifest_versions_match_the_code_and_the_wheel():
    # 5.0 APIs are used unguarded; the wheel is cp311, the Python of Blender 4.2-5.0 only.
    assert MANIFEST["blender_version_min"] == "5.0.0"
    assert MANIFEST["blender_version_max"] == "5.1.0"
    assert _version(MANIFEST["blender_version_min"]) <= bpy.app.version < _version(MANIFEST["blender_version_max"])
    assert sys.version_info[:2] == (3, 11)
    assert MANIFEST["license"] == ["SPDX:GPL-3.0-or-later"]
    assert "GNU GENERAL PUBLIC LICENSE" in (ROOT / "LICENSE").read_text() and \
        "Version 3, 29 June 2007" in (ROOT / "LICENSE").read_text()
    assert MANIFEST["copyright"] and MANIFEST["copyright"][0].split()[0].isdigit()


def test_repository_root_is_not_a_buildable_extension_source():
    # Why tools/build_extension.sh exists (documented in docs/install.md and the manifest): Blender's
    # build keeps relative paths and needs __init__.py at the top, the add-on is in restir_addon/.
    proc = subprocess.run([PYTHON, str(BLENDER_EXT), "validate", str(ROOT)], capture_output=True, text=True)
    assert proc.returncode != 0 and "__init__.py" in proc.stdout + proc.stderr, proc.stdout + proc.stderr
    assert "Blender's build puts" in (ROOT / "tools/build_extension.sh").read_text()


def test_build_script_shows_progress():
    _, out = built_extension()
    steps = [line for line in out.splitlines() if line.startswith("[build_extension")]
    # Every step is announced with the elapsed seconds, and the last line names the zip.
    assert [s.split("]")[1].split()[0] for s in steps[:-1]][-4:] == ["2/5", "3/5", "4/5", "5/5"], steps
    assert all(s.split("]")[0].split()[-1].rstrip("s").isdigit() for s in steps), steps
    assert "done: dist/restir-0.1.0.zip" in steps[-1]
    assert "needs GLIBC_" in out and "-> platform tag" in out


def test_zip_passes_blenders_validator():
    zip_path, _ = built_extension()
    assert zip_path.name == f"restir-{MANIFEST['version']}.zip"
    proc = subprocess.run([PYTHON, str(BLENDER_EXT), "validate", str(zip_path)], capture_output=True, text=True)
    assert proc.returncode == 0 and "Success" in proc.stdout, proc.stdout + proc.stderr
    z = zipfile.ZipFile(zip_path)
    packed = tomllib.loads(z.read("blender_manifest.toml").decode())
    # The packed manifest is the repository's plus the bundled wheel, nothing else changed.
    assert {k: v for k, v in packed.items() if k != "wheels"} == MANIFEST
    assert len(packed["wheels"]) == 1 and packed["wheels"][0].lstrip("./") in z.namelist()
    assert "LICENSE" in z.namelist() and "__init__.py" in z.namelist()
    assert not [n for n in z.namelist() if "__pycache__" in n]


@requires_native
def test_extension_zip_installs_and_renders(tmp_path):
    assert BLENDER_EXT.exists()
    zip_path, _ = built_extension()
    exr = tmp_path / "ext.exr"
    user = tmp_path / "user"
    proc = run_subprocess(textwrap.dedent(f"""
        import os
        os.environ["BLENDER_USER_RESOURCES"] = {str(user)!r}
        import bpy, sys, addon_utils
        r = bpy.ops.extensions.package_install_files(
            filepath={str(zip_path)!r}, repo="user_default", enable_on_install=True)
        assert r == {{"FINISHED"}}, r
        assert "bl_ext.user_default.restir.engine" in sys.modules
        assert "restir_addon" not in sys.modules
        ext_dir = bpy.utils.user_resource("EXTENSIONS", path="user_default/restir")
        assert ext_dir.startswith({str(user)!r}) and os.path.isfile(os.path.join(ext_dir, "engine.py")), ext_dir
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
