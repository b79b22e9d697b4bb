# pytest setup for the add-on tests: isolated Blender user dir, add-on registered once per session,
# an empty factory scene per test.
import os
import sys
import tempfile
from pathlib import Path

# Must happen before `import bpy`: bpy writes its extension cache into the user resources.
_USER_RESOURCES = tempfile.mkdtemp(prefix="restir-blender-user-")
os.environ["BLENDER_USER_RESOURCES"] = _USER_RESOURCES

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import bpy  # noqa: E402
import pytest  # noqa: E402

import restir_addon  # noqa: E402


@pytest.fixture(scope="session", autouse=True)
def addon():
    restir_addon.register()
    yield restir_addon
    restir_addon.unregister()


def _fp_env_api():
    import ctypes
    try:
        libc = ctypes.CDLL(None)
        return libc.fegetenv, libc.fesetenv, ctypes.create_string_buffer(64)
    except (OSError, AttributeError):
        return None


_FP = _fp_env_api()
if _FP is not None:
    _FP[0](_FP[2])  # the interpreter's floating-point environment (MXCSR) at start-up


@pytest.fixture(autouse=True)
def _fp_environment():
    # Test isolation: a Reference-mode F12 runs native parallel_for on Blender's thread, which
    # leaves flush-to-zero/denormals-are-zero set there (test_render.py::
    # test_reference_render_keeps_caller_denormals, xfail); later tests must not inherit it.
    yield
    if _FP is not None:
        _FP[1](_FP[2])


@pytest.fixture(autouse=True)
def scene(addon):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield bpy.context.scene


def pytest_configure(config):
    config.addinivalue_line("markers", "native: needs the _restir_native module")
