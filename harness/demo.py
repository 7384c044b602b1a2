"""`make demo`: the main job on defaults.

Prints the calibrated preset tables against the thesis (Tables 3-2 and 3-3).
"""

from __future__ import annotations

import sys

from droopstop import BladeModel
from droopstop.calibration import calibration, format_calibration
from droopstop.presets import get_preset


def frequency_tables(n_elements: int = 24) -> bool:
    ok = True
    for name in ("model_blade", "h46_blade"):
        model = BladeModel(get_preset(name), n_elements)
        rows = calibration(model, name)
        print(format_calibration(rows, f"\n== {model.describe()}"))
        ok &= all(r.ok for r in rows)
    return ok


def main() -> int:
    ok = frequency_tables()
    print("\ncalibration:", "all targets met" if ok else "SOME TARGETS MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
