"""Write the calibrated default torque curve to swm_gym/data/calibrated_curve.json.

    python scripts/calibrate_curve.py

The derivation is swm_gym.physics.calibration.derive_calibrated_curve (docs/torque_curve.md);
tests/test_calibration.py checks that the shipped file equals a fresh derivation.
"""

from __future__ import annotations

import json
from pathlib import Path

from swm_gym.physics.calibration import derive_calibrated_curve
from swm_gym.physics.torque_curve import (
    CALIBRATION_DEFLECTION_DEG,
    CALIBRATION_PEAK_DEG,
    CALIBRATION_TORQUE_NM,
)

OUT = Path(__file__).resolve().parents[1] / "swm_gym" / "data" / "calibrated_curve.json"


def main() -> None:
    c = derive_calibrated_curve()
    data = {
        "comment": (
            "The default torque curve f(phi) (calibrated, docs/torque_curve.md): one "
            "derivative-of-Gaussian term peaking at peak_deg, scaled so that the largest static "
            "alpha deflection over the Table 1 rows under ext_torque_nm about X equals "
            "deflection_deg. tests/test_calibration.py re-derives it."
        ),
        "command": "python scripts/calibrate_curve.py",
        "peak_deg": CALIBRATION_PEAK_DEG,
        "deflection_deg": CALIBRATION_DEFLECTION_DEG,
        "ext_torque_nm": CALIBRATION_TORQUE_NM,
        "widths_rad": list(c.widths),
        "weights": list(c.weights),
    }
    OUT.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
