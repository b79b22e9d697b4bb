# RESTIR test scenes: scripted bpy scenes (import as `tests.scenes`, or `scenes` from tests/).
"""Small test scenes built by script in the current bpy session.

    from tests.scenes import SCENES, SCENE_INFO, analytic
    sc = SCENES["analytic_disk"]()                  # resets the session, returns the scene
    expected = SCENE_INFO["analytic_disk"].expected(sc)   # (h, w), row 0 = bottom

`analytic` is importable without bpy (pure numpy); the builders need bpy.
"""

from . import analytic  # noqa: F401  (no bpy dependency)

try:
    import bpy  # noqa: F401
except ImportError:  # pragma: no cover - analytic formulas usable without Blender
    SCENES, SCENE_INFO = {}, {}
else:
    from .library import SCENE_INFO, SCENES, SceneInfo  # noqa: F401
    from . import semantics  # noqa: F401,E402  (registers its scenes in SCENES)
    from . import textures  # noqa: F401,E402  (registers the image-texture scenes)

__all__ = ["SCENES", "SCENE_INFO", "SceneInfo", "analytic"]
