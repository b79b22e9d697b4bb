# pytest setup for the ReSTIR core tests: native module only (no Blender), shared scene and
# reference caches so each reference image is rendered once per test session.
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

import pytest  # noqa: E402

# Required, not optional: without the native module these tests must fail (tests/conftest.py).
import _restir_native  # noqa: F401,E402


class SceneCache:
    """name -> (scene, width, height); name -> RefStats. Built lazily, kept for the session."""

    def __init__(self):
        self.scenes = {}
        self.refs = {}

    def scene(self, name):
        if name not in self.scenes:
            import rt_scenes
            self.scenes[name] = rt_scenes.named_scene(name)
        return self.scenes[name]

    def ref(self, name, batches=16, spp=128):
        key = (name, batches, spp)
        if key not in self.refs:
            import rt_scenes
            s, w, h = self.scene(name)
            self.refs[key] = rt_scenes.reference_stats(s, w, h, batches=batches, spp=spp)
        return self.refs[key]


@pytest.fixture(scope="session")
def scenes():
    return SceneCache()
