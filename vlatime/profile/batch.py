"""What a batch of passes costs: a profile's batch curves, read between the sizes measured.

A batch curve is a model stage's latency measured at several batch sizes B
(such as 1, 2, 4, 8; `Stages.batch`): one pass of that stage over B inputs
at once. `batch_cost(profile, stage, B)` is that latency for any B up to the
largest size measured:

- at a measured size, the measured distribution;
- between two measured sizes b1 < B < b2, the distribution at b1 with its
  latencies scaled so that its mean lies on the straight line between the two
  measured means: the mean interpolates linearly, the shape is that of the
  measured size below;
- B = 1, where the curve has no point there, is the stage itself (a batch of
  one is the pass the profile times);
- beyond the largest size measured it refuses: a batch curve bends (weights
  are read once per batch while activations and the KV cache grow with it),
  and a line through its last two points says nothing about where.

`expert_step_chunk` without a curve of its own reads `expert_step`'s, as the
stage itself does when the profile has no chunk step of its own.

This is the one place the simulator asks what a batch costs, so a profile
whose curves come from elsewhere (a what-if device's model of batched work)
needs nothing but its curves.
"""

from __future__ import annotations

import bisect
from typing import TYPE_CHECKING, Optional

from vlatime.errors import VlatimeError
from vlatime.profile.distributions import Constant

if TYPE_CHECKING:  # pragma: no cover
    from vlatime.profile.distributions import Distribution
    from vlatime.profile.schema import Profile, Stages

BATCH_STAGES = ("observe", "expert_step", "expert_step_chunk", "guided_step", "predictor", "observe_vision")
"""The model stages a batch curve may be measured for: what runs on the accelerator."""
#: The largest batch a curve may name: far past any server's batch, and a size a
#: fleet simulation can still form (one pass per robot).
MAX_BATCH = 4096


def stage_distribution(stages: Stages, stage: str) -> Optional[Distribution]:
    """The stage's own distribution (a batch of one), or None where the profile has no such stage."""
    if stage == "expert_step_chunk":
        return stages.chunk_step()
    return getattr(stages, stage, None)


def measured(stages: Stages, stage: str) -> dict:
    """The batch sizes the profile measures for `stage`, as written (empty where it has no curve)."""
    points = stages.batch.get(stage)
    if points is None and stage == "expert_step_chunk" and stages.expert_step_chunk is None:
        points = stages.batch.get("expert_step")
    return points or {}


def curve(stages: Stages, stage: str) -> dict[int, Distribution]:
    """The points of `stage`'s batch curve, by size (empty where it has none),
    with the stage itself at B = 1 where the curve does not measure 1."""
    points = measured(stages, stage)
    if not points:
        return {}
    out = dict(points)
    own = stage_distribution(stages, stage)
    if 1 not in out and own is not None:
        out[1] = own
    return dict(sorted(out.items()))


def largest(stages: Stages, stage: str) -> int:
    """The largest batch of `stage` the profile measures (0 without a curve)."""
    points = curve(stages, stage)
    return max(points) if points else 0


def _check_size(B) -> int:
    if isinstance(B, bool) or not isinstance(B, int) or B < 1:
        raise VlatimeError(f"a batch size is a whole number >= 1, got {B!r}")
    return B


def interpolate(points: dict[int, Distribution], B: int) -> Distribution:
    """The latency at `B` between measured `points` (sorted by size; B within them)."""
    if B in points:
        return points[B]
    sizes = list(points)
    i = bisect.bisect_left(sizes, B)
    b1, b2 = sizes[i - 1], sizes[i]
    lo, hi = points[b1], points[b2]
    m1, m2 = lo.mean(), hi.mean()
    target = m1 + (m2 - m1) * (B - b1) / (b2 - b1)
    if m1 <= 0:
        return Constant(value_ms=max(0.0, target))
    return lo.scaled(max(0.0, target) / m1)


def batch_cost(profile: Profile, stage: str, B: int) -> Distribution:
    """One pass of `stage` over a batch of `B` on `profile` (see the module docstring).

    A batch of one is the stage itself; a larger one needs the stage's batch
    curve and a size no larger than the largest measured (VlatimeError,
    naming the profile, the stage and what to do, otherwise).
    """
    B = _check_size(B)
    if stage not in BATCH_STAGES:
        raise VlatimeError(f"{stage!r} is no model stage a batch is costed for; valid: {', '.join(BATCH_STAGES)}")
    st = profile.stages
    own = stage_distribution(st, stage)
    if own is None:
        raise VlatimeError(f"profile {profile.name!r} has no {stage} stage")
    points = curve(st, stage)
    if B == 1:
        return points.get(1, own)
    if not points:
        raise VlatimeError(
            f"profile {profile.name!r} has no batch curve for {stage}, so a batch of {B} has no cost: "
            "measure one (vlatime profile --batch 1,2,4,8) or say how to cost it (--batch-cost serial|flat)"
        )
    top = max(points)
    if B > top:
        raise VlatimeError(
            f"profile {profile.name!r} measures {stage} batches up to {top}; a batch of {B} would be "
            f"extrapolated: measure larger batches, or cap the batch at {top} (static:{top}:MS, continuous:{top})"
        )
    return interpolate(points, B)
