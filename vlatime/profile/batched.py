"""`vlatime profile --batch 1,2,4,8`: each model stage timed over batches of B robots.

A server that batches robots runs one pass of a stage over B members at
once (`vlatime.components.policies.batched`: B observations, B KV caches,
B members' action tokens). For each size B this times that pass, with the
same samples and warm-up as the batch-1 stages:

- `observe`: the vision share over the B x images frames and the prefix
  pass over B observations (the fixed frames of B synthetic observations,
  no camera capture: what the server does with B requests);
- `observe_vision`: the vision share alone;
- `predictor`: the saliency predictor's head over B first-image embeddings;
- `expert_step`: one AFM forward of B members (one action token each);
- `expert_step_chunk`: one Euler step of B members' chunks;
- `guided_step`: one RTC step (forward and VJP) of B members.

The expert stages run against the B caches the batched observe gave and
advance B samplers in lockstep, restarted (untimed) at the end of a chunk,
as the batch-1 stages do. The results are the profile's batch curves
(`Stages.batch`, read by `vlatime.profile.batch`): stage -> {B: the fitted
distribution of one batched pass}. Raw samples are kept as `<stage>@B<B>`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Iterator, Sequence

from vlatime.errors import VlatimeError
from vlatime.profile.batch import BATCH_STAGES, MAX_BATCH
from vlatime.profile.distributions import Distribution, fit
from vlatime.profile.timing import StageTiming

if TYPE_CHECKING:
    from vlatime.profile.stages import Bench

#: The raw-sample key of a stage at a batch size.
RAW_KEY = "{stage}@B{batch}"


#: The most batch sizes one curve holds.
MAX_SIZES = 64


def check_batch(batch) -> int:
    if isinstance(batch, bool) or not isinstance(batch, int) or not 1 <= batch <= MAX_BATCH:
        raise VlatimeError(f"a batch size is a whole number from 1 to {MAX_BATCH}, got {batch!r}")
    return batch


def parse_sizes(text: str) -> list[int]:
    """Batch sizes: `1,2,4,8`, or `lo..hi` (every size between, both included)."""
    text = str(text).strip()
    try:
        if ".." in text and "," not in text:
            lo, hi = (int(x) for x in text.split("..", 1))
            if hi < lo or hi - lo + 1 > MAX_SIZES:
                raise VlatimeError(f"--batch {text!r}: a range of 1 to {MAX_SIZES} sizes, lo..hi")
            sizes = list(range(lo, hi + 1))
        else:
            sizes = [int(x) for x in text.split(",")]
    except ValueError:
        raise VlatimeError(f"--batch expects whole numbers like 1,2,4,8 or 1..16, got {text!r}") from None
    if len(sizes) > MAX_SIZES:
        raise VlatimeError(f"--batch has {len(sizes)} sizes, more than the {MAX_SIZES} a curve holds")
    if len(set(sizes)) != len(sizes):
        raise VlatimeError(f"--batch {text!r} names a size twice")
    return sorted(check_batch(b) for b in sizes)


def parse_batch(batch) -> tuple[int, ...]:
    """`vlatime profile --batch`: sizes as `parse_sizes` reads them (which `vlatime whatif
    --batch` reads too), or a list of ints; None: no sizes."""
    if batch is None:
        return ()
    return tuple(parse_sizes(",".join(map(str, batch)) if isinstance(batch, (list, tuple)) else batch))


def batch_stages(stages: Sequence[str]) -> tuple[str, ...]:
    """The requested stages a batch curve is timed for, in `BATCH_STAGES`' order."""
    return tuple(s for s in BATCH_STAGES if s in stages)


class _Batch:
    """B synthetic observations and what the batched passes over them leave behind."""

    def __init__(self, b: Bench, size: int) -> None:
        from vlatime.components.policies import batched
        from vlatime.components.policies.policy import Observation

        p = b.policy
        self.size = size
        state = b.robot_state()
        frames = [p.example_observation(seed=b.seed + i, frame_size=224).frames for i in range(size)]
        self.obs = [Observation(f, b.base.text_ids, state) for f in frames]
        self.embeddings = batched.embed_many(p, self.obs)
        self.kv = batched.prefix_many(p, self.embeddings, self.obs)

    def observe(self, b: Bench) -> None:
        from vlatime.components.policies import batched

        self.embeddings = batched.embed_many(b.policy, self.obs)
        self.kv = batched.prefix_many(b.policy, self.embeddings, self.obs)


def _lockstep(step: Callable[..., object], start: Callable[[int], object], n: int) -> Callable[[int], Iterator[None]]:
    """B samplers in lockstep: `start(k)` the members' first state, `step(x, ts, dts)` the next."""

    def run(k: int) -> Iterator[None]:
        x = start(k)
        for i in range(n):
            x = step(x, [i / n] * _rows(x), [1.0 / n] * _rows(x))
            yield None

    return run


def _rows(x) -> int:
    return int(x.shape[0])


def _expert_runs(b: Bench, batch: _Batch) -> dict[str, tuple[Callable[[int], Iterator[None]], int]]:
    """Each expert stage's lockstep samplers over `batch`, and how many steps one runs."""
    import torch

    from vlatime.components.policies import batched
    from vlatime.components.policies.flow import OffsetFreeNormalizer, rtc_prefix_weights

    p, s, kv, B = b.policy, b.policy.spec, batch.kv, batch.size
    normalizer = OffsetFreeNormalizer(-torch.ones(s.action_dim), torch.ones(s.action_dim))

    def noise(k: int):
        return torch.cat([p.initial_noise(b.seed + k + i) for i in range(B)])

    def states(_k: int):
        x = normalizer.normalize(b.robot_state().to(p.device, torch.float32)).to(p.dtype)
        return x.view(1, 1, -1).expand(B, 1, -1).contiguous()

    previous = noise(10_000)
    weights = rtc_prefix_weights(s.chunk, frozen=1, overlap=max(1, s.chunk // 2), device=p.device).expand(B, -1)
    return {
        "expert_step": (
            _lockstep(lambda x, ts, dts: batched.afm_step_many(p, x, ts, dts, kv)[1], states, s.chunk),
            s.chunk,
        ),
        "expert_step_chunk": (
            _lockstep(lambda x, ts, dts: batched.chunk_step_many(p, x, ts, dts, kv), noise, s.denoise_steps),
            s.denoise_steps,
        ),
        "guided_step": (
            _lockstep(
                lambda x, ts, dts: batched.guided_step_many(p, x, ts, dts, kv, previous, weights),
                noise,
                s.denoise_steps,
            ),
            s.denoise_steps,
        ),
    }


def _time_size(b: Bench, stages: Sequence[str], size: int) -> dict[str, StageTiming]:
    """Every stage of `stages` at batch `size`."""
    import torch

    from vlatime.components.policies import batched
    from vlatime.profile.stages import Steps

    batch = _Batch(b, size)
    out: dict[str, StageTiming] = {}
    label = lambda stage: f"{stage} (B={size})"  # noqa: E731
    if "observe" in stages:
        out["observe"] = b.time(label("observe"), lambda: batch.observe(b))
    if "observe_vision" in stages:
        out["observe_vision"] = b.time(label("observe_vision"), lambda: batched.embed_many(b.policy, batch.obs))
    if "predictor" in stages:
        images = b.policy.spec.images
        first = batch.embeddings[::images]
        gen = torch.Generator().manual_seed(b.seed)
        dim = b.policy.spec.predictor.action_dim
        pending = [torch.randn(size, dim, generator=gen) * 0.05 for _ in range(b.warmup + b.samples)]
        it = iter(pending)
        out["predictor"] = b.time(label("predictor"), lambda: batched.predictor_many(b.policy, first, next(it)))
    for stage, (start, length) in _expert_runs(b, batch).items():
        if stage in stages:
            steps = Steps(start, length)
            out[stage] = b.time(label(stage), steps.step, setup=steps.setup)
    return out


def time_batches(b: Bench, stages: Sequence[str], sizes: Sequence[int]) -> dict[str, dict[int, StageTiming]]:
    """stage -> {B: its timing at batch B}, for the batch stages among `stages` at every size."""
    wanted = batch_stages(stages)
    out: dict[str, dict[int, StageTiming]] = {s: {} for s in wanted}
    for size in sizes:
        for stage, timing in _time_size(b, wanted, size).items():
            out[stage][size] = timing
    return {s: c for s, c in out.items() if c}


def curves(timings: dict[str, dict[int, StageTiming]]) -> dict[str, dict[int, Distribution]]:
    """The profile's `Stages.batch`: each stage's fitted distribution at each size."""
    return {s: {B: fit(t.samples_ms) for B, t in sorted(c.items())} for s, c in timings.items()}


def raw(timings: dict[str, dict[int, StageTiming]], which: str = "samples_ms") -> dict[str, list[float]]:
    """The timings' samples (or warm-ups) under `RAW_KEY` names, for the profile's raw samples."""
    out = {}
    for s, c in timings.items():
        for B, t in sorted(c.items()):
            xs = getattr(t, which)
            if xs:
                out[RAW_KEY.format(stage=s, batch=B)] = list(xs)
    return out


def samples(timings: dict[str, StageTiming], batches: dict, which: str = "samples_ms") -> dict[str, list[float]]:
    """A profile's raw samples (or warm-ups): each stage's, then each batch point's (`raw`)."""
    return {**{k: list(getattr(t, which)) for k, t in timings.items() if getattr(t, which)}, **raw(batches, which)}
