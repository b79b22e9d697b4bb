# The report of bench/reference_noise.py: ratios, the goal count and the files it could not score.
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench import reference_noise as R  # noqa: E402


def _run(relmse, wall):
    return {"relmse": relmse, "spread": (relmse * 0.9, relmse * 1.1), "wall": wall}


def test_report_counts_the_goal_per_file_and_lists_skipped_files():
    results = {
        "within.blend": {"pixels": 100, "floor": 1e-3, "cycles": _run(0.10, 2.0), "tree": _run(0.14, 1.5),
                         "power": _run(0.50, 1.0)},
        "noisier.blend": {"pixels": 100, "floor": 1e-3, "cycles": _run(0.10, 2.0), "tree": _run(0.20, 1.5),
                          "power": _run(0.30, 1.0)},
        "slower.blend": {"pixels": 100, "floor": 1e-3, "cycles": _run(0.10, 1.0), "tree": _run(0.10, 1.5),
                         "power": _run(0.30, 1.0)},
        "black.blend": {"skip": "Cycles renders it black"},
    }
    text = R.report(results, "2026-12-25 12:00", 1.0)
    assert "| `within.blend` | 100 | 0.1000 (2.00 s) | 0.1400" in text
    assert "**1.40x**" in text and "**2.00x**" in text and "5.00x" in text
    assert "at equal samples: 2 of 3 scored files" in text
    assert "no slower per F12: 1 of 3" in text
    assert "Not scored: `black.blend`: Cycles renders it black." in text
    assert "do not edit by hand" in text
