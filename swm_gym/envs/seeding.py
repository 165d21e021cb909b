"""Seeds: what ``reset(seed=)`` accepts, and independent streams derived from one seed.

``reset(seed=s)`` takes a Python int or any numpy integer (``np.int64(7)``) >= 0, in the single
and the vector env alike; anything else (a negative number, a float, a bool, a string) is
refused with one message, :data:`SEED_ERROR`. The v0 ids keep Gymnasium's convention: the
vector env's sub-env i of ``reset(seed=s)`` is seeded ``s + i``.

Jobs that need many streams (the trainer's envs, its periodic evaluation, a sweep's
validation) derive them with :func:`spawn_seeds`: ``SeedSequence(root, spawn_key=(purpose,))
.spawn(n)``, each child as a 128-bit integer seed. Two roots, or two purposes of one root,
give streams that share nothing (unlike ``seed + i``, under which training seeds 1 and 2
shared 15 of their 16 env streams), and none of them is a ``seed + i`` stream of the
benchmark (whose sequences have no spawn key).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["PURPOSES", "SEED_ERROR", "check_seed", "spawn_seeds"]

SEED_ERROR = "seed: must be None or an integer >= 0 (int or numpy integer), got {!r}"
# the purposes of derived streams (their spawn keys): never reuse a number for another use
PURPOSES = {"train_envs": 0, "train_eval": 1, "sweep_validation": 2}


def check_seed(seed: Any) -> int | None:
    """``seed`` as a Python int (None stays None); ValueError with :data:`SEED_ERROR`."""
    if seed is None:
        return None
    if isinstance(seed, bool | np.bool_) or not isinstance(seed, int | np.integer):
        raise ValueError(SEED_ERROR.format(seed))
    if seed < 0:
        raise ValueError(SEED_ERROR.format(seed))
    return int(seed)


def spawn_seeds(root: int, n: int, purpose: str) -> list[int]:
    """``n`` independent integer seeds of stream ``purpose`` (a key of :data:`PURPOSES`)
    under the root seed ``root`` (see the module doc)."""
    checked = check_seed(root)
    if checked is None:
        raise ValueError(SEED_ERROR.format(None))
    if purpose not in PURPOSES:
        raise ValueError(f"purpose: one of {sorted(PURPOSES)}, got {purpose!r}")
    seq = np.random.SeedSequence(checked, spawn_key=(PURPOSES[purpose],))
    words = [c.generate_state(4, dtype=np.uint32) for c in seq.spawn(int(n))]
    return [int.from_bytes(w.astype("<u4").tobytes(), "little") for w in words]
