"""The physical plants' claims, measured (docs/model.md sections 10 and 12, docs/spin_map.md):
the back-EMF constant and the speeds where it meets the 48 V supply, the zero-tilt stiffness
with and without PM-iron cogging, the averaged (spin-rotated) tilt model's eigenvalues
against the spin rate, the Floquet exponents of the env's linearized motion along its orbit,
and the open-loop tilt of the env itself (zero action, from a 0.05 and a 2 deg tilt) at each
spin level, for SWMPhysical-v0 and SWMPhysical-v1.

    python scripts/physical_claims.py [--out docs/physical_claims.json]

About 3 minutes (one env compile per id); prints a line per measurement.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from swm_gym.experiments.tilt_stability import (
    averaged_eigenvalues,
    averaged_growth,
    back_emf,
    floquet,
    open_loop,
    orbit_stiffness,
    stiffness,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("docs/physical_claims.json"))
    args = ap.parse_args()
    from swm_gym.physics.params import physical, physical_v1

    t0 = time.time()
    res: dict = {}
    for name, p, env_id in (
        ("SWMPhysical-v0", physical(), "SWMPhysical-v0"),
        ("SWMPhysical-v1", physical_v1(), "SWMPhysical-v1"),
    ):
        r = {"back_emf": back_emf(p), "stiffness": stiffness(p)}
        st = r["stiffness"]
        r["averaged_model"] = averaged_eigenvalues(
            p, st["em_tilt_average"] + st["cogging_tilt_spin_average"]
        )
        print(f"[{time.time() - t0:6.1f} s] {name}: back-EMF {r['back_emf']}, stiffness "
              f"EM {st['em_tilt_average']:.2f} + cogging {st['cogging_tilt_spin_average']:.2f} "
              f"N m/rad, averaged model stable from {r['averaged_model']['stable_from_rpm']} rpm",
              flush=True)  # fmt: skip
        r["open_loop"] = open_loop(env_id, t0)
        # the averaged linear model along each speed's own orbit, against the env's growth
        for rec in r["open_loop"]:
            fl = floquet(env_id, rec["level"], rec["interval_ms"] * 1e-3)
            if fl is not None:
                rec["floquet"] = fl
                print(
                    f"[{time.time() - t0:6.1f} s] {env_id} {rec['rpm']:7.2f} rpm: Floquet tilt "
                    f"exponent {fl['max_tilt_exponent']:+.2f}/s over {fl['seconds']:.2f} s",
                    flush=True,
                )
            orb = orbit_stiffness(env_id, rec["level"], rec["interval_ms"] * 1e-3)
            if orb is None:
                continue
            rec["orbit"] = orb
            lin = averaged_growth(p, orb["k_mean"], orb["spin_rate"])
            rec["averaged_model_growth"] = lin
            print(
                f"[{time.time() - t0:6.1f} s] {env_id} {rec['rpm']:7.2f} rpm: orbit tilt "
                f"stiffness {orb['k_eigs'][0]:+.2f} / {orb['k_eigs'][1]:+.2f} N m/rad, averaged "
                f"model growth {lin:+.2f}/s",
                flush=True,
            )
        res[name] = r
    args.out.write_text(json.dumps(res, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
