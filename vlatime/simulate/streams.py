"""A run's random streams: one seed per stage and one for the pipeline's
decisions, and the distribution each stage draws from.

Both engines take their streams from here (the SimPy engine draws them one
at a time, the vector engine in blocks ahead), which is what lets them agree
to the bit.
"""

from __future__ import annotations

from typing import Optional, Union

import numpy as np

from vlatime.profile.distributions import Constant
from vlatime.profile.schema import STAGES, Profile

#: Stages whose random streams come first, in this order: adding a stage later
#: must not change the streams (and so the results) of the stages before it.
_STREAM_ORDER = ("observe", "expert_step", "expert_step_chunk", "execute", "predictor", "transport", "guided_step")
#: Streams that are not stages, after every stage's: a network link's losses.
EXTRA_STREAMS = ("network_loss",)
#: Stages added after `EXTRA_STREAMS`, whose streams come after them, in this order.
LATE_STAGES = ("reply_transport", "execute_cold", "send")


def stream_seeds(
    seed: Union[int, np.random.SeedSequence],
) -> tuple[np.random.SeedSequence, dict[str, np.random.SeedSequence]]:
    """The seeds of a run: the pipeline's decision stream, and one per stage
    (those of `_STREAM_ORDER` first, in that order, then the rest), then
    `EXTRA_STREAMS` (a seed's first children do not depend on how many are spawned).
    `seed` is a number, or a `SeedSequence` of its own (each robot of a fleet has one)."""
    later = [s for s in STAGES if s not in _STREAM_ORDER and s not in LATE_STAGES]
    tail = later + list(EXTRA_STREAMS) + list(LATE_STAGES)
    if isinstance(seed, np.random.SeedSequence):
        # a copy: spawning counts on the sequence itself, and a second run of it must see the same streams
        root = np.random.SeedSequence(seed.entropy, spawn_key=seed.spawn_key, pool_size=seed.pool_size)
    else:
        root = np.random.SeedSequence(seed)
    seeds = root.spawn(len(_STREAM_ORDER) + 1 + len(tail))
    streams = dict(zip(_STREAM_ORDER, seeds))
    streams.update(zip(tail, seeds[len(_STREAM_ORDER) + 1 :]))
    return seeds[len(_STREAM_ORDER)], streams


def stage_distributions(profile: Profile, transport_ms: Optional[float] = None, network=None) -> dict:
    """The distribution each stage draws from, for the stages the profile has
    (`expert_step_chunk` falls back to `expert_step`; a pipeline's `transport`
    setting replaces the profile's). With a `network` (a
    `vlatime.simulate.network.NetworkRun`), `transport` is the link's random
    part on top of the profile's (`Link.jitter`)."""
    st = profile.stages
    out = {}
    for name in STAGES:
        dist = getattr(st, name)
        if name == "expert_step_chunk":
            dist = st.chunk_step()
        elif name in ("transport", "reply_transport") and transport_ms is not None and dist is not None:
            dist = Constant(value_ms=transport_ms)
        if name in ("transport", "reply_transport") and dist is not None and network is not None:
            dist = network.link.jitter(host=dist)
        if dist is not None:  # guided_step and observe_vision are optional
            out[name] = dist
    return out
