# What the last export of each scene ignored or approximated (read by the Scene Support panel).
"""The warnings of the last F12 render and of the last viewport sync, per scene.

The engine (F12, on Blender's render thread) and the viewport session (main thread) record the
warnings of every export here; ui.RESTIR_PT_scene_support reads them on the main thread. Nothing
is written into the .blend: ID data must not be changed from a render, and the list describes one
export, not the scene. One record per (scene name, source); a dict assignment of an immutable
record is atomic under the GIL, so no lock is needed.
"""
import time
from dataclasses import dataclass
from typing import Dict, Optional, Tuple

F12 = "F12 render"
VIEWPORT = "Viewport"


@dataclass(frozen=True)
class SupportReport:
    scene: str
    source: str                 # F12 | VIEWPORT
    view_layer: str
    warnings: Tuple[str, ...]   # every message, in export order (none dropped)
    time: float                 # time.time() of the export

    def clock(self):
        return time.strftime("%H:%M:%S", time.localtime(self.time))


_REPORTS: Dict[Tuple[str, str], SupportReport] = {}


def record(scene_name, source, warnings, view_layer=""):
    """Store the warnings of one export (any iterable of str; a Warnings keeps its order)."""
    rep = SupportReport(str(scene_name), source, str(view_layer), tuple(str(w) for w in warnings),
                        time.time())
    _REPORTS[(rep.scene, source)] = rep
    return rep


def last_report(scene_name, source=None) -> Optional[SupportReport]:
    """The newest record of scene_name (of that source, if given), or None."""
    if source is not None:
        return _REPORTS.get((str(scene_name), source))
    reps = [r for (s, _), r in list(_REPORTS.items()) if s == str(scene_name)]
    return max(reps, key=lambda r: r.time) if reps else None


def reports(scene_name):
    """Every source's newest record of scene_name, newest first."""
    reps = [r for (s, _), r in list(_REPORTS.items()) if s == str(scene_name)]
    return sorted(reps, key=lambda r: r.time, reverse=True)


def clear():
    _REPORTS.clear()


def report_lines(warnings):
    """The full report text, one line per warning: what Blender's report() and the console get."""
    msgs = [str(w) for w in warnings]
    n = len(msgs)
    head = f"RESTIR: {n} warning{'s' if n != 1 else ''} (ignored or approximated, value used):"
    return "\n".join([head] + [f"  - {m}" for m in msgs])
