"""What an iteration of a batch lasts: the profile's batch curves, or what the user says to assume.

A batch of one piece lasts that piece's own draw (the scheduler never asks
here). An iteration of b >= 2 pieces of one kind draws its length from the
distribution of one pass over a batch of b:

- `measured` (the default): the profile's batch curve
  (`Profile.batch_cost`), interpolated between the sizes measured; a profile
  without a curve for a kind, or a batch past the largest size measured, is
  refused with the one-line error naming what to measure;
- `serial`: b passes one after the other (the stage's latency times b): the
  pessimistic bound, batching saves nothing;
- `flat`: one pass whatever b (the stage's own latency): the optimistic
  bound, a pass that reads its weights and nothing else.

Without curves vlatime does not guess which of these a model is nearer:
batching needs curves, or one of the two bounds asked for by name.

`observe_rest`, what is left of observe after its vision share ran (an
early observation the saliency gate let through), costs the observe batch
with its mean cut by the vision batch's mean.
"""

from __future__ import annotations

from typing import Iterator

from vlatime.errors import VlatimeError
from vlatime.fleet.seeds import batch_rng
from vlatime.profile.batch import stage_distribution
from vlatime.profile.distributions import Constant, Distribution
from vlatime.profile.schema import Profile

HOW = ("measured", "serial", "flat")
#: Every kind of pass a server asks for, in a fixed order (it numbers their streams).
KINDS = ("observe", "expert_step", "expert_step_chunk", "guided_step", "predictor", "observe_vision", "observe_rest")


class BatchCost:
    """The length of a batch's iterations (see the module docstring), on streams of the fleet's `seed`."""

    def __init__(self, profile: Profile, how: str = "measured", seed: int = 0) -> None:
        if how not in HOW:
            raise VlatimeError(f"unknown --batch-cost {how!r}; valid: {', '.join(HOW)}")
        self.profile = profile
        self.how = how
        self.seed = seed
        self._dists: dict[tuple[str, int], Distribution] = {}
        self._streams: dict[tuple[str, int], Iterator[float]] = {}

    def distribution(self, kind: str, b: int) -> Distribution:
        """One pass of `kind` over a batch of `b` (VlatimeError where it has no cost)."""
        key = (kind, b)
        d = self._dists.get(key)
        if d is None:
            d = self._dists[key] = self._distribution(kind, b)
        return d

    def _distribution(self, kind: str, b: int) -> Distribution:
        if kind == "observe_rest":
            whole, vision = self.distribution("observe", b), self.distribution("observe_vision", b)
            m = whole.mean()
            return whole.scaled(max(0.0, m - vision.mean()) / m) if m > 0 else Constant(value_ms=0.0)
        if kind not in KINDS:
            raise VlatimeError(f"no batch cost for a pass of kind {kind!r}")
        if self.how == "measured":
            return self.profile.batch_cost(kind, b)
        own = stage_distribution(self.profile.stages, kind)
        if own is None:
            raise VlatimeError(f"profile {self.profile.name!r} has no {kind} stage")
        return own.scaled(float(b)) if self.how == "serial" else own

    def check(self, kinds, b: int) -> None:
        """Fail now, not in the middle of a run, where a batch of `b` of any of `kinds` has no cost."""
        if b >= 2:
            for kind in kinds:
                self.distribution(kind, b)

    def draw(self, kind: str, b: int) -> float:
        """The length of the next iteration of `b` pieces of `kind`, in ms."""
        key = (kind, b)
        it = self._streams.get(key)
        if it is None:
            it = self._streams[key] = self.distribution(kind, b).stream(batch_rng(self.seed, KINDS.index(kind), b))
        return next(it)
