# RESTIR render-engine add-on: registration entry point (properties, engine, operators, ui).
from . import compositor, engine, operators, properties, ui

# Registration order follows the layering (compositor's handlers read scene.restir, so it comes
# after properties); unregister runs in reverse.
_MODULES = (properties, compositor, engine, operators, ui)
_registered = False


def register():
    global _registered
    if _registered:  # registering twice must not leave duplicates or raise
        unregister()
    for m in _MODULES:
        m.register()
    _registered = True


def last_render_stats():
    """Counters of the last ReSTIR-mode render (rays, per-pass ms, frames)."""
    return engine.last_render_stats()


def unregister():
    global _registered
    if not _registered:
        return
    for m in reversed(_MODULES):
        m.unregister()
    _registered = False
