"""A fleet's random streams, all from its one seed.

Robot 0 draws from the seed itself, exactly as `vlatime simulate --seed`
does, so a fleet of one robot is that run; robot i > 0, the batches and the
random stagger each draw from a `SeedSequence` of their own, spawned under
`FLEET_KEY` (a spawn key no run's stage streams use: theirs are (0,) to
(8,)). A robot's streams depend on its index alone, so adding robots to a
fleet changes nothing the others draw.
"""

from __future__ import annotations

from typing import Union

import numpy as np

#: The spawn key under which a fleet's own streams live.
FLEET_KEY = 0xF1EE7
_ROBOT, _BATCH, _STAGGER = 0, 1, 2


def robot_seed(seed: int, index: int) -> Union[int, np.random.SeedSequence]:
    """The seed robot `index` of a fleet run with `seed` draws its stages from."""
    if index == 0:
        return seed
    return np.random.SeedSequence(seed, spawn_key=(FLEET_KEY, _ROBOT, index))


def batch_rng(seed: int, kind: int, size: int) -> np.random.Generator:
    """The stream the iterations of `size` pieces of kind number `kind` draw their lengths from."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(FLEET_KEY, _BATCH, kind, size)))


def stagger_rng(seed: int) -> np.random.Generator:
    """The stream random start offsets are drawn from."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(FLEET_KEY, _STAGGER)))
