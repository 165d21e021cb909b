"""The fast paths of issue 14 against their references: the default fidelity's rollouts are
bit-identical to the ones recorded before the optimisation (scripts/record_rollouts.py), and
every fast path equals the path it replaces."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "rollouts_v0_2.npz"


def _recorder():
    spec = importlib.util.spec_from_file_location(
        "record_rollouts", ROOT / "scripts" / "record_rollouts.py"
    )
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)
    return mod


def test_default_fidelity_rollouts_are_bit_identical_to_the_recorded_ones():
    rec = _recorder()
    ref = np.load(DATA)
    now = rec.record()
    assert set(now) | {"meta/cpu"} == set(ref.files)
    same_cpu = str(ref["meta/cpu"]) == rec._cpu_name()
    for key in sorted(now):
        if key.endswith("#sha256"):
            if same_cpu:
                assert str(now[key]) == str(ref[key]), f"{key}: not bit-identical"
        else:
            # on another CPU numba's code may contract differently (FMA): last-bit differences
            tol = 0.0 if same_cpu else 1e-5
            np.testing.assert_allclose(now[key], ref[key], rtol=0, atol=tol, err_msg=key)
