"""What a batch costs: each stage run once over B inputs stacked on the batch dimension.

A server batching B robots' requests runs each operation once over all of
them, so at batch size B a stage's `Cost` becomes

- FLOPs (matrix, vector, fused): B times one member's;
- weight bytes: one member's: the weights are read once per batch;
- activation and KV-cache bytes: B times one member's, each member having its own;
- launches: one member's: a batched operation is still one launch.

The latency model (`latency.predict`) turns the batched cost into ms at the
efficiencies the what-if uses for the stage's family, so a stage that is
memory- or launch-bound at B = 1 (an expert step) gets cheaper per member as
B grows until its compute term binds. (Assumed, as the calibration cannot
tell otherwise from a batch-1 profile: the efficiencies do not change with B.
An embedding lookup reads each member's rows: counted with the weights,
those few rows are read once, a slight undercount.)

The memory check covers B of everything that is per member: the weights
once, B prefix KV caches and B members' live activations (`memory.footprint`).

`batch_curves(w, sizes)` gives, for a what-if `w`, each predicted stage's
cost at each batch size: a mapping stage -> {B: ms} (`BatchCurves.ms`) and,
for a simulator, stage -> {B: Distribution} (`BatchCurves.distributions`:
the what-if profile's own distribution at B = 1, scaled to each B's
prediction), with `BatchCurves.cost(stage, B)` for one of them.
`BatchCurves.stages_batch()` is the same in the shape of a profile's `stages.batch`
(the sizes that fit), and `BatchCurves.on(profile)` the derived profile carrying
it: what `vlatime whatif --batch ... --out P.json` writes, for `vlatime fleet`.
docs/concepts/batch-curves.md describes the data for other code.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Sequence

from vlatime.errors import VlatimeError
from vlatime.profile.batch import MAX_BATCH
from vlatime.profile.batched import MAX_SIZES, check_batch, parse_sizes
from vlatime.profile.distributions import Constant, Distribution
from vlatime.whatif.ops import Cost

if TYPE_CHECKING:  # pragma: no cover
    from vlatime.profile.schema import Profile

__all__ = ["MAX_BATCH", "MAX_SIZES", "BatchCurves", "batch_curves", "batched", "check_batch", "parse_sizes"]

_PER_MEMBER = ("matmul_flops", "vector_flops", "fused_flops", "activation_bytes", "kv_bytes")


def batched(cost: Cost, batch: int) -> Cost:
    """`cost` run once over `batch` members (see the module docstring)."""
    check_batch(batch)
    return Cost(**{f.name: getattr(cost, f.name) * (batch if f.name in _PER_MEMBER else 1) for f in fields(cost)})


@dataclass
class BatchCurves:
    """Each predicted stage's cost at each batch size, and the memory each size needs."""

    sizes: list[int]
    ms: dict[str, dict[int, float]]
    """stage -> {B: predicted ms of one batched run}."""
    distributions: dict[str, dict[int, Distribution]]
    """stage -> {B: the stage's distribution at B} (the what-if profile's, scaled)."""
    memory_gb: dict[int, float]
    usable_gb: float

    def fits(self, batch: int) -> bool:
        return self.memory_gb[batch] <= self.usable_gb

    @property
    def max_fitting(self) -> int:
        """The largest listed batch size that fits (0: none)."""
        return max((b for b in self.sizes if self.fits(b)), default=0)

    def cost(self, stage: str, batch: int) -> Distribution:
        """The stage's distribution at `batch`, one of the listed sizes that fits."""
        if stage not in self.distributions:
            raise VlatimeError(f"no batch curve for stage {stage!r}; there are: {', '.join(self.distributions)}")
        if batch not in self.memory_gb:
            raise VlatimeError(f"batch {batch} is not on the curve (sizes: {', '.join(map(str, self.sizes))})")
        if not self.fits(batch):
            raise VlatimeError(
                f"batch {batch} does not fit: {self.memory_gb[batch]:.2f} GB needed, {self.usable_gb:.1f} GB usable"
            )
        return self.distributions[stage][batch]

    def stages_batch(self) -> dict[str, dict[int, Distribution]]:
        """The curves in the shape of a profile's `stages.batch` (`vlatime.profile.batch`,
        what `vlatime fleet` reads): each stage at every listed size that fits, so a
        fleet on the derived profile forms no batch the device cannot hold (a larger one
        is refused as past the largest size measured). Empty where no size fits."""
        fit = [b for b in self.sizes if self.fits(b)]
        return {s: {b: c[b] for b in fit} for s, c in self.distributions.items()} if fit else {}

    def on(self, profile: Profile) -> Profile:
        """`profile` (the what-if's derived one) carrying these curves as its `stages.batch`."""
        stages = profile.stages.model_copy(update={"batch": self.stages_batch()})
        return profile.model_copy(update={"stages": stages})

    def per_member_ms(self, stage: str, batch: int) -> float:
        """What one member of a batch costs: the batched run's time over B."""
        return self.ms[stage][batch] / batch

    def to_json(self) -> dict:
        return {
            "sizes": self.sizes,
            "ms": {s: {str(b): v for b, v in c.items()} for s, c in self.ms.items()},
            "distributions": {s: {str(b): d.model_dump() for b, d in c.items()} for s, c in self.distributions.items()},
            "memory_gb": {str(b): v for b, v in self.memory_gb.items()},
            "usable_gb": self.usable_gb,
            "fits": {str(b): self.fits(b) for b in self.sizes},
        }


def batch_curves(w, sizes: Sequence[int]) -> BatchCurves:
    """The batch curves of what-if `w` (`vlatime.whatif.derive.WhatIf`) at `sizes`."""
    from vlatime.components.policies.presets import spec
    from vlatime.whatif.cost import stage_costs
    from vlatime.whatif.latency import FAMILIES, predict
    from vlatime.whatif.memory import footprint

    sizes = sorted({check_batch(b) for b in sizes})
    if not sizes:
        raise VlatimeError("a batch curve needs at least one batch size")
    prof = w.profile
    target, dtype = spec(prof.model.name, prof.model.preset), prof.hardware.dtype or "bf16"
    costs = stage_costs(target, dtype)
    ms: dict[str, dict[int, float]] = {}
    dists: dict[str, dict[int, Distribution]] = {}
    for r in w.rows:
        eff = w.efficiencies[FAMILIES[r.stage]]
        one = r.prediction.ms
        base = getattr(prof.stages, r.stage, None) or Constant(value_ms=one)
        ms[r.stage] = {b: predict(batched(costs[r.stage], b), w.device, eff, dtype).ms for b in sizes}
        dists[r.stage] = {b: base.scaled(ms[r.stage][b] / one) if one > 0 else base for b in sizes}
    memory = {b: footprint(target, dtype, batch=b).total_gb for b in sizes}
    return BatchCurves(sizes, ms, dists, memory, w.device.usable_gb)
