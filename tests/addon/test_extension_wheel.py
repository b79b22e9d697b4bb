# The installable extension as users get it: tools/build_extension.sh bundles the native core as a
# cp311 x86-64 wheel whose platform tag must match the glibc / libstdc++ symbol versions it really
# needs (read from the ELF file here); installing the zip through bpy's extension API, in a Python
# that can NOT see the developer's build of _restir_native, installs the bundled wheel, enables the
# add-on and renders.
import io
import os
import re
import struct
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

from test_extension_package import built_extension

ROOT = Path(__file__).resolve().parents[2]
SHT_GNU_VERNEED = 0x6FFFFFFE


@pytest.fixture(scope="module")
def extension_zip():
    return built_extension()[0]


def _wheel(zip_path):
    z = zipfile.ZipFile(zip_path)
    wheels = [n for n in z.namelist() if n.startswith("wheels/") and n.endswith(".whl")]
    assert len(wheels) == 1, z.namelist()
    return wheels[0].split("/")[-1], zipfile.ZipFile(io.BytesIO(z.read(wheels[0])))


def _module_bytes(zip_path):
    _, whl = _wheel(zip_path)
    sos = [n for n in whl.namelist() if n.endswith(".so")]
    assert sos == ["_restir_native.cpython-311-x86_64-linux-gnu.so"], whl.namelist()
    return whl.read(sos[0])


def elf_version_needs(data):
    """{needed file: [version names]} from an ELF64 little-endian file's .gnu.version_r section, i.e.
    every symbol version the dynamic loader must find for the file to load."""
    assert data[:4] == b"\x7fELF" and data[4] == 2 and data[5] == 1, "not an ELF64 LE file"
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    needs = {}
    for _name, stype, _flags, _addr, offset, _size, link, info, _align, _entsize in sections:
        if stype != SHT_GNU_VERNEED:
            continue
        strtab = sections[link][4]

        def cstr(i):
            return data[strtab + i:data.index(b"\0", strtab + i)].decode()
        vn = offset
        for _ in range(info):  # sh_info = number of Verneed entries
            _ver, cnt, file_, aux, nxt = struct.unpack_from("<HHIII", data, vn)
            names, va = [], vn + aux
            for _ in range(cnt):
                _hash, _vflags, _other, name, vnext = struct.unpack_from("<IHHII", data, va)
                names.append(cstr(name))
                va += vnext
            needs[cstr(file_)] = names
            vn += nxt
            if not nxt:
                break
    return needs


def max_version(needs, prefix):
    vs = [tuple(int(x) for x in v[len(prefix) + 1:].split("."))
          for names in needs.values() for v in names if re.fullmatch(prefix + r"_[0-9.]+", v)]
    return ".".join(map(str, max(vs))) if vs else None


def test_elf_parser_agrees_with_objdump(extension_zip, tmp_path):
    so = tmp_path / "m.so"
    so.write_bytes(_module_bytes(extension_zip))
    needs = elf_version_needs(so.read_bytes())
    out = subprocess.run(["objdump", "-T", str(so)], capture_output=True, text=True, check=True).stdout
    from_symbols = set(re.findall(r"\((GLIBC(?:XX)?_[0-9.]+|CXXABI_[0-9.]+|GCC_[0-9.]+)\)", out))
    parsed = {v for names in needs.values() for v in names}
    assert from_symbols == parsed, (sorted(from_symbols ^ parsed), needs)
    assert "libc.so.6" in needs


def test_platform_tag_and_docs_match_the_measured_glibc_requirement(extension_zip):
    """The wheel must not claim more portability than its symbol versions allow, and docs/install.md
    must state the measured requirement. manylinux_2_28 (RHEL 8, Blender's own baseline) allows
    GLIBC <= 2.28, GLIBCXX <= 3.4.25 (GCC 8's libstdc++), CXXABI <= 1.3.11."""
    name, whl = _wheel(extension_zip)
    needs = elf_version_needs(_module_bytes(extension_zip))
    glibc, glibcxx, cxxabi = (max_version(needs, p) for p in ("GLIBC", "GLIBCXX", "CXXABI"))
    print(f"\nwheel {name} requires GLIBC {glibc}, GLIBCXX {glibcxx}, CXXABI {cxxabi}; needs {needs}")

    def le(a, b):
        return a is None or tuple(map(int, a.split("."))) <= tuple(map(int, b.split(".")))
    fits_2_28 = le(glibc, "2.28") and le(glibcxx, "3.4.25") and le(cxxabi, "1.3.11")
    tag = name[:-4].split("-")[-1]
    wheel_meta = next(whl.read(n).decode() for n in whl.namelist() if n.endswith(".dist-info/WHEEL"))
    assert f"Tag: cp311-cp311-{tag}" in wheel_meta, wheel_meta
    assert tag == ("manylinux_2_28_x86_64" if fits_2_28 else "linux_x86_64"), (tag, glibc, glibcxx, cxxabi)

    doc = (ROOT / "docs/install.md").read_text()
    m = re.search(r"requires \*\*glibc ([0-9.]+)\*\* and \*\*GLIBCXX_([0-9.]+|none)\*\*", doc)
    assert m, "docs/install.md must state the wheel's measured glibc / GLIBCXX requirement"
    assert (m.group(1), m.group(2)) == (glibc, glibcxx or "none"), \
        f"docs/install.md says glibc {m.group(1)} / GLIBCXX_{m.group(2)}, the wheel needs {glibc} / {glibcxx}"
    assert f"platform tag `{tag}`" in doc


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
        # A Diffuse 0.8 material: the closed form below (a plane with no material would get
        # Cycles' default surface, a Principled BSDF with a specular layer).
        mat = bpy.data.materials.new("d")
        nt = mat.node_tree
        for n in list(nt.nodes):
            if n.type == "BSDF_PRINCIPLED":
                nt.nodes.remove(n)
        dif = nt.nodes.new("ShaderNodeBsdfDiffuse")
        dif.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
        nt.links.new(dif.outputs["BSDF"], nt.nodes["Material Output"].inputs["Surface"])
        me.materials.append(mat)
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
