"""The random streams of one env: where each random draw of an episode comes from.

An episode draws its start (the initial tilt), its target schedule, its plant (domain
randomization), its disturbance and its sensor noise. :class:`Streams` names one generator per
purpose (:data:`PURPOSES`), in two layouts (``TaskConfig.rng_streams``):

- ``"shared"`` (v0): one generator behind every name, so the draws interleave in the order
  target, start, plant, disturbance, then sensor-noise blocks as the episode runs. Switching
  one draw off (a disturbance of bound 0 draws nothing in some kinds) shifts every later one,
  which is why v0's "clean twin" of an orientation-mode episode redrew its sensor noise.
- ``"independent"`` (v1): ``SeedSequence(seed).spawn(5)``, one child per purpose in the order
  of :data:`PURPOSES`; each stream depends on the seed alone, so switching one draw off
  leaves the others bit-identical (tests/test_env_v1.py).

``reset(seed=s)`` keeps Gymnasium's convention in both: the same ``s`` gives the same episode.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

__all__ = ["PURPOSES", "Streams", "new_streams", "restore_streams", "streams_state"]

PURPOSES = ("start", "target", "plant", "disturbance", "sensor")


class Streams(NamedTuple):
    """One generator per purpose (the same object behind every name when shared)."""

    start: np.random.Generator
    target: np.random.Generator
    plant: np.random.Generator
    disturbance: np.random.Generator
    sensor: np.random.Generator


def new_streams(seed: int | None, layout: str) -> Streams:
    """The streams of an env seeded with ``seed`` (None: fresh entropy) in ``layout``
    ("shared" or "independent", :data:`swm_gym.envs.config.RNG_STREAMS`)."""
    if layout == "shared":
        g = np.random.default_rng(seed)
        return Streams(g, g, g, g, g)
    children = np.random.SeedSequence(seed).spawn(len(PURPOSES))
    return Streams(*(np.random.default_rng(s) for s in children))


def streams_state(s: Streams) -> Any:
    """JSON-able state: one bit-generator state (shared) or a list of five (independent)."""
    if all(g is s[0] for g in s):
        return s[0].bit_generator.state
    return [g.bit_generator.state for g in s]


def restore_streams(state: Any, layout: str) -> Streams:
    """Streams from :func:`streams_state`'s output (checked by envs.state_check first)."""
    if layout == "shared":
        g = np.random.default_rng()
        g.bit_generator.state = state
        return Streams(g, g, g, g, g)
    gens = []
    for st in state:
        g = np.random.default_rng()
        g.bit_generator.state = st
        gens.append(g)
    return Streams(*gens)
