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

import bpy  # noqa: F401,E402  (required: without it these tests must fail, tests/conftest.py)
import pytest  # noqa: E402


@pytest.fixture(scope="session")
def cycles_cache():
    """Session cache of Cycles renders: (scene, spp, seeds) -> stack (K, H, W, 4)."""
    return {}
