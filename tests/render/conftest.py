# pytest setup for the render comparisons: repo root on sys.path, bpy required, shared caches.
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
# Keep Blender's user resources out of $HOME (same convention as tests/addon/conftest.py).
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="restir-blender-user-"))

import pytest  # noqa: E402

try:
    import bpy  # noqa: F401,E402
except ImportError:  # pragma: no cover
    bpy = None


def pytest_collection_modifyitems(config, items):
    if bpy is not None:
        return
    skip = pytest.mark.skip(reason="bpy is not importable")
    for it in items:
        if "tests/render" in str(it.fspath).replace(os.sep, "/"):
            it.add_marker(skip)


@pytest.fixture(scope="session")
def cycles_cache():
    """Session cache of Cycles renders: (scene, spp, seeds) -> stack (K, H, W, 4)."""
    return {}
