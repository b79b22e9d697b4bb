"""The layer order holds: an include (C++) or import (Python) that points upward fails here.

C++ (native/src/restir/<layer>/): core < accel < scene < restir < render < bindings (the BVH sits
under the scene, as in Cycles and Mitsuba: accel/ takes triangle arrays and callbacks); only accel/
includes Embree and only bindings/ includes nanobind. Python (restir_addon/): utils < native < oidn
< compositor < properties < operators < export < viewport < engine < ui < presets < the package
__init__; only native.py imports the compiled core. A module may use its own layer and the ones below it.
"""
import ast
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parent.parent
SRC = ROOT / "native" / "src" / "restir"
CPP_LAYERS = ["core", "accel", "scene", "restir", "render", "bindings"]
# Upward includes that exist today, each with the reason it is not fixed yet. Any other upward
# include fails; removing one of these makes its entry stale, which fails too.
KNOWN_CPP = {}

PY_LAYERS = ["utils", "native", "oidn", "compositor", "properties", "operators", "export", "viewport",
             "engine", "ui", "presets",
             "__init__"]

INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]([^">]+)[">]', re.M)


def _cpp_files():
    return sorted(p for p in SRC.rglob("*") if p.suffix in (".h", ".cpp"))


def _layer_of(rel):
    return rel.split("/", 1)[0]


def test_cpp_includes_point_down_only():
    upward, seen_known = [], set()
    for path in _cpp_files():
        rel = path.relative_to(SRC).as_posix()
        here = _layer_of(rel)
        if here not in CPP_LAYERS:
            continue
        for inc in INCLUDE.findall(path.read_text(encoding="utf-8")):
            if not inc.startswith("restir/"):
                continue
            target = inc[len("restir/"):]
            there = _layer_of(target)
            if rel.endswith("_test.cpp") or there not in CPP_LAYERS:
                continue
            if CPP_LAYERS.index(there) > CPP_LAYERS.index(here):
                if (rel, target) in KNOWN_CPP:
                    seen_known.add((rel, target))
                else:
                    upward.append(f"{rel} includes {target}")
    assert not upward, "upward includes: " + "; ".join(upward)
    assert seen_known == set(KNOWN_CPP), f"stale KNOWN_CPP entries: {set(KNOWN_CPP) - seen_known}"


def test_only_accel_touches_embree_and_only_bindings_touch_nanobind():
    for path in _cpp_files():
        rel = path.relative_to(SRC).as_posix()
        for inc in INCLUDE.findall(path.read_text(encoding="utf-8")):
            if inc.startswith("embree4/"):
                assert rel.startswith("accel/"), f"{rel} includes {inc}"
            if inc.startswith("nanobind/"):
                assert rel.startswith("bindings/"), f"{rel} includes {inc}"


def _py_layer(path):
    rel = path.relative_to(ROOT / "restir_addon")
    if rel.parts[0] in ("export", "presets"):  # packages: one layer each
        return rel.parts[0]
    return rel.stem


def _imports(tree, path):
    """(module name relative to restir_addon, or '_restir_native'/'other') for each import."""
    pkg = path.relative_to(ROOT / "restir_addon").parts[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                out.append(node.module or "")
                continue
            base = list(pkg[:len(pkg) - (node.level - 1)]) if node.level > 1 else list(pkg)
            mod = base + (node.module.split(".") if node.module else [])
            if node.module:
                out.append("restir_addon." + ".".join(mod))
            else:
                out += ["restir_addon." + ".".join(base + [a.name]) for a in node.names]
    return out


def test_python_imports_point_down_only():
    upward = []
    for path in sorted((ROOT / "restir_addon").rglob("*.py")):
        here = _py_layer(path)
        assert here in PY_LAYERS, f"{path.name}: not in the layer list {PY_LAYERS}"
        for name in _imports(ast.parse(path.read_text(encoding="utf-8")), path):
            if name.split(".")[0] == "_restir_native":
                assert path.name == "native.py", f"{path} imports the compiled core"
                continue
            if not name.startswith("restir_addon."):
                continue
            parts = name.split(".")[1:]
            there = "export" if parts[0] == "export" else parts[0]
            if there not in PY_LAYERS:
                continue
            if PY_LAYERS.index(there) > PY_LAYERS.index(here):
                upward.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not upward, "upward imports: " + "; ".join(upward)


def test_the_checker_sees_a_violation(tmp_path, monkeypatch):
    """The C++ rule is not vacuous: a fake core file that includes render/ is reported."""
    fake = tmp_path / "restir"
    (fake / "core").mkdir(parents=True)
    (fake / "core" / "x.h").write_text('#include "restir/render/restir_session.h"\n')
    monkeypatch.setattr(__import__(__name__), "SRC", fake)
    try:
        test_cpp_includes_point_down_only()
    except AssertionError as e:
        assert "core/x.h includes render/restir_session.h" in str(e)
    else:
        raise AssertionError("an upward include was not reported")


MAX_NATIVE_LINES = 700  # issue 11: one file per pass, none a catch-all


def test_no_native_source_file_exceeds_700_lines():
    long = []
    for path in _cpp_files():
        n = path.read_text(encoding="utf-8").count("\n")
        if n > MAX_NATIVE_LINES:
            long.append(f"{path.relative_to(SRC).as_posix()} ({n} lines)")
    assert _cpp_files(), f"no C++ sources under {SRC}"
    assert not long, f"over {MAX_NATIVE_LINES} lines: " + ", ".join(long)


def test_test_file_basenames_are_unique():
    """pytest imports test modules by basename (rootdir-relative without packages): two
    test_x.py in different folders stop the whole run at collection."""
    seen = {}
    for path in sorted((ROOT / "tests").rglob("test_*.py")):
        seen.setdefault(path.name, []).append(str(path.relative_to(ROOT)))
    dup = {k: v for k, v in seen.items() if len(v) > 1}
    assert len(seen) > 20 and not dup, dup
