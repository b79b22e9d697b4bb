# RESTIR test harness: render one test scene with K seeds in a child process (crash isolation).
"""Run: python -m tests.harness.render_worker --scene NAME --engine RESTIR --spp 64
            --seeds 1,2,3,4 --out stack.npz [--mode REFERENCE] [--set frames=16 ...]

--set NAME=VALUE (repeatable) sets scene.restir.NAME (dotted for the groups, e.g.
temporal.bias_correction=RAY_TRACED); VALUE is parsed as a Python literal when it is one
(16, 0.5, True), else taken as a string (an enum item).

Writes stack (K, H, W, 4) float32 and seconds (K,) to --out. A segfault of bpy/our engine
(docs/robustness-notes.md, "Render results": bpy 5.0.1 crashes when a render with write_still produces no result) then
fails one test instead of the whole pytest session. Exit code 3: engine not available.
"""

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", required=True)
    ap.add_argument("--engine", default="RESTIR")
    ap.add_argument("--spp", type=int, required=True)
    ap.add_argument("--seeds", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--mode", default=None, help="scene.restir.render_mode")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="scene.restir.NAME = VALUE (RESTIR only; repeatable)")
    a = ap.parse_args(argv)

    import numpy as np

    from tests.harness.cycles import engine_available, render_seeds
    from tests.scenes import SCENES

    if a.engine == "RESTIR":
        try:
            import restir_addon
            restir_addon.register()
        except Exception as exc:  # noqa: BLE001
            print(f"cannot register restir_addon: {exc}", file=sys.stderr)
            return 3
    sc = SCENES[a.scene]()
    if not engine_available(a.engine):
        print(f"engine {a.engine} not registered", file=sys.stderr)
        return 3
    opts = {"mode": a.mode} if a.mode else {}
    if a.set:
        import ast
        settings = {}
        for item in a.set:
            k, _, v = item.partition("=")
            try:
                settings[k] = ast.literal_eval(v)
            except (ValueError, SyntaxError):
                settings[k] = v
        opts["settings"] = settings
    seeds = [int(s) for s in a.seeds.split(",")]
    stack, secs = render_seeds(sc, a.engine, a.spp, seeds, **opts)
    np.savez(a.out, stack=stack, seconds=np.asarray(secs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
