"""The native core inside Blender's process (docs/embree.md, Symbol interposition).

Blender's binary has its own libembree4.so.4 (4.4.0) and libtbb.so.12 in the global symbol scope; the
PyPI embreex module brings a second, renamed Embree + TBB. Each case renders a fixed scene in a
subprocess (a crash fails one test, not the session) and must give the bit-identical image of a clean
process, report Embree 4.4.0 and bind every rtc* symbol of _restir_native to bpy's library.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
WORKER = HERE / "_embree_worker.py"


def site_packages():
    import _restir_native

    return Path(_restir_native.__file__).resolve().parent


def bpy_lib():
    return site_packages() / "bpy" / "lib"


def run_worker(tmp_path, mode, preload=False, ld_debug=False):
    out = tmp_path / f"{mode}{'_preload' if preload else ''}.json"
    env = dict(os.environ)
    # Only the sanitizer runtimes that `make sanitize` preloads survive: an ASan-built module aborts
    # unless ASan's runtime is the first library of the process.
    keep = [p for p in env.pop("LD_PRELOAD", "").split()
            if os.path.basename(p).startswith(("libasan.", "libubsan."))]
    if preload:
        keep += [str(bpy_lib() / "libtbb.so.12"), str(bpy_lib() / "libembree4.so.4")]
    if keep:
        env["LD_PRELOAD"] = " ".join(keep)
    debug_base = tmp_path / f"ld_{mode}{'_preload' if preload else ''}"
    if ld_debug:
        env["LD_DEBUG"] = "bindings"
        env["LD_DEBUG_OUTPUT"] = str(debug_base)
    proc = subprocess.run([sys.executable, str(WORKER), mode, str(out)], env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, f"worker {mode} (preload={preload}) exited with {proc.returncode}\n" \
                                 f"stdout:\n{proc.stdout[-3000:]}\nstderr:\n{proc.stderr[-3000:]}"
    report = json.loads(out.read_text())
    bindings = []
    if ld_debug:
        for f in tmp_path.glob(debug_base.name + ".*"):
            with open(f, errors="replace") as fh:
                for line in fh:
                    if "_restir_native" in line and "symbol `rtc" in line:
                        bindings.append(line.strip())
    return report, bindings


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    report, _ = run_worker(tmp_path_factory.mktemp("clean"), "clean")
    assert report["finite"] and report["combined_mean"] > 0.0
    return report


def bound_libraries(bindings):
    """Files the dynamic linker bound _restir_native's rtc* references to ("binding file A to B: ...")."""
    libs = set()
    for line in bindings:
        head = line.split(": normal symbol")[0]
        if " to " in head:
            libs.add(os.path.realpath(head.split(" to ")[-1].split(" [")[0].strip()))
    return libs


def check(report, clean_report, bindings, expect_only_bpy):
    bpy_embree = os.path.realpath(bpy_lib() / "libembree4.so.4")
    assert report["version"]["embree"] == "4.4.0"
    assert report["version"]["embree_last_error"] == ""
    assert report["finite"]
    assert report["combined_sha256"] == clean_report["combined_sha256"], "render differs from a clean process"
    assert report["depth_sha256"] == clean_report["depth_sha256"]
    libs = report["embree_libraries"]
    assert bpy_embree in libs
    if expect_only_bpy:
        assert libs == [bpy_embree], libs
    if bindings:
        assert bound_libraries(bindings) == {bpy_embree}, "\n".join(bindings[:10])


def test_clean_process_uses_bpys_embree(clean):
    assert clean["version"]["embree"] == "4.4.0"
    assert clean["embree_libraries"] == [os.path.realpath(bpy_lib() / "libembree4.so.4")]
    assert not clean["bpy_loaded"]


def test_a_after_import_bpy(tmp_path, clean):
    report, bindings = run_worker(tmp_path, "bpy", ld_debug=True)
    assert report["bpy_loaded"]
    assert bindings, "LD_DEBUG=bindings recorded no rtc* binding of _restir_native"
    check(report, clean, bindings, expect_only_bpy=True)


def test_b_blender_libraries_preloaded_in_global_scope(tmp_path, clean):
    report, bindings = run_worker(tmp_path, "bpy", preload=True, ld_debug=True)
    assert bindings
    check(report, clean, bindings, expect_only_bpy=True)


def test_c_embreex_first_then_bpy_with_preload(tmp_path, clean):
    report, bindings = run_worker(tmp_path, "embreex_first", preload=True, ld_debug=True)
    # Two Embrees in the process: embreex's renamed copy and bpy's; ours must be bpy's.
    assert len(report["embree_libraries"]) == 2, report["embree_libraries"]
    assert any("libembree4-" in os.path.basename(p) for p in report["embree_libraries"])
    assert bindings
    check(report, clean, bindings, expect_only_bpy=False)


def test_embreex_without_blender(tmp_path, clean):
    report, bindings = run_worker(tmp_path, "embreex_only", ld_debug=True)
    assert bindings
    check(report, clean, bindings, expect_only_bpy=False)
