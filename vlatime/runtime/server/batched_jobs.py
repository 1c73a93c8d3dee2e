"""The server's jobs on batching lanes: each piece a member of a batched forward.

`BatchedJobs` is `Jobs` (the same requests, replies, spans and seeds) with
every lane piece handed to a `BatchLane` as a pass of its kind
(`vlatime.runtime.server.batcher`). A pass's member is one of the classes
below: it holds one request's inputs and state, and its kind's kernel runs
one piece of every member of a batch as one forward over B
(`vlatime.components.policies.batched`), then hands each member its row:

- `_Observing`: vision share and prefix pass (`observe`), or one of them
  (`observe_vision`, `observe_rest`: a gated observation's two halves);
- `_Predicting`: the saliency predictor's head (`predictor`);
- `_Chunk`: a chunk's Euler steps (`expert_step_chunk`), its frozen prefix held
  before each step and after the last, as `VLAPolicy.denoise` holds it;
- `_Guided`: RTC guided steps (`guided_step`);
- `_Streaming`: AFM forwards (`expert_step`), each action emitted as it exists;
  a cancelled stream leaves its batch at the next piece.

Each member's spans carry the batch's times, so a member's log reads as the
FIFO lane's: `vision` then `observe`, one `generate` per step. The members'
KV caches are stacked for a batch and the stack kept while the members stay
the same (continuous batching with no one joining or leaving).
"""

from __future__ import annotations

import itertools
import time
from typing import TYPE_CHECKING, Any, Callable, Optional

from vlatime.runtime.server.batcher import BatchLanes, Work
from vlatime.runtime.server.jobs import Emit, Jobs
from vlatime.runtime.server.lane import Spans

if TYPE_CHECKING:
    import torch

    from vlatime.components.policies.kv import PrefixKV
    from vlatime.components.policies.policy import Observation

_serial = itertools.count()


class _Member:
    """One request's pass: what its kernel reads, and its result once finished."""

    def __init__(self, kernel: Callable[[list], None], spans: Spans) -> None:
        self.kernel, self.spans = kernel, spans
        self.serial = next(_serial)
        self.out: Any = None

    def finished(self) -> bool:
        return self.out is not None

    def result(self) -> Any:
        return self.out


class _Observing(_Member):
    def __init__(self, kernel, spans: Spans, obs: Observation, embeddings: Optional[torch.Tensor] = None) -> None:
        super().__init__(kernel, spans)
        self.obs, self.embeddings = obs, embeddings


class _Predicting(_Member):
    def __init__(self, kernel, spans: Spans, first: torch.Tensor, pending: torch.Tensor) -> None:
        super().__init__(kernel, spans)
        self.first, self.pending = first, pending


class _Steps(_Member):
    """A generation of `n` pieces from `x`, against its cache `kv`."""

    def __init__(self, kernel, spans: Spans, kv: PrefixKV, x: torch.Tensor, n: int) -> None:
        super().__init__(kernel, spans)
        self.kv, self.x, self.n, self.i = kv, x, n, 0

    def finished(self) -> bool:
        return self.i >= self.n

    def result(self) -> Any:
        return self.x


class _Chunk(_Steps):
    def __init__(self, kernel, spans, kv, x, n: int, prefix: Optional[torch.Tensor], frozen: int) -> None:
        super().__init__(kernel, spans, kv, x, n)
        self.prefix, self.frozen = (prefix, frozen) if prefix is not None and frozen > 0 else (None, 0)

    def held(self, x: torch.Tensor) -> torch.Tensor:
        import torch

        return x if self.prefix is None else torch.cat([self.prefix[:, : self.frozen], x[:, self.frozen :]], dim=1)


class _Guided(_Steps):
    def __init__(self, kernel, spans, kv, x, n: int, prev: torch.Tensor, weights: torch.Tensor) -> None:
        super().__init__(kernel, spans, kv, x, n)
        self.prev, self.weights = prev, weights


class _Streaming(_Steps):
    def __init__(self, kernel, spans, kv, x, n: int, emit: Emit, cancelled, saliency) -> None:
        super().__init__(kernel, spans, kv, x, n)
        self.emit, self.cancelled, self.saliency = emit, cancelled, saliency
        self.stopped = False

    def finished(self) -> bool:
        return self.stopped or self.i >= self.n


class BatchedJobs(Jobs):
    """`Jobs` whose lane pieces are members of batched forwards (see the module docstring)."""

    def __init__(self, policy, lanes: BatchLanes, **kw) -> None:
        super().__init__(policy, lanes, **kw)
        self._stacks: dict[str, tuple[tuple[int, ...], Any]] = {}

    def _pass(self, kind: str, member: _Member) -> Any:
        return self.lanes.of(kind).run(Work(kind, member, member.spans))

    def _stack(self, kind: str, members: list[_Steps]):
        """The members' caches as one batch, kept while the same members run on."""
        from vlatime.components.policies.batched import stack

        key = tuple(m.serial for m in members)
        kept = self._stacks.get(kind)
        if kept is None or kept[0] != key:
            kept = self._stacks[kind] = (key, stack([m.kv for m in members]))
        return kept[1]

    def _timed(self, work: Callable[[], Any]) -> tuple[Any, int, int]:
        t0 = time.monotonic_ns()
        out = work()
        self.sync()
        return out, t0, time.monotonic_ns()

    # -- the pieces, as passes --------------------------------------------------------------

    def _observe(self, obs, spans):
        return self._pass("observe", _Observing(self._observe_kernel, spans, obs))

    def _vision(self, obs, spans):
        return self._pass("observe_vision", _Observing(self._vision_kernel, spans, obs))

    def _predict(self, first, pending, spans):
        return self._pass("predictor", _Predicting(self._predictor_kernel, spans, first, pending))

    def _prefix(self, embeddings, obs, spans):
        return self._pass("observe_rest", _Observing(self._prefix_kernel, spans, obs, embeddings))

    def _steps(self, steps) -> int:
        return self.spec.denoise_steps if steps is None else steps

    def _denoise(self, kv, noise, steps, prefix, frozen, spans):
        m = _Chunk(self._chunk_kernel, spans, kv, noise, self._steps(steps), prefix, frozen)
        return self._pass("expert_step_chunk", m)

    def _guided(self, kv, noise, prev, weights, steps, spans):
        m = _Guided(self._guided_kernel, spans, kv, noise, self._steps(steps), prev, weights)
        return self._pass("guided_step", m)

    def _stream_actions(self, kv, obs, h, spans, emit, cancelled, saliency) -> None:
        import torch

        x = self.normalizer.normalize(obs.state.to(self.policy.device, torch.float32)).to(self.policy.dtype)
        m = _Streaming(self._afm_kernel, spans, kv, x.view(1, 1, -1), h, emit, cancelled, saliency)
        self._pass("expert_step", m)

    # -- the kernels: one piece of every member, one forward ---------------------------------

    def _observe_kernel(self, members: list[_Observing]) -> None:
        from vlatime.components.policies.batched import embed_many, member, prefix_many

        obs = [m.obs for m in members]
        emb, t0, t1 = self._timed(lambda: embed_many(self.policy, obs))
        kv, _, t2 = self._timed(lambda: prefix_many(self.policy, emb, obs))
        for i, m in enumerate(members):
            m.spans.add("vision", t0, t1)
            m.spans.add("observe", t1, t2)
            m.out = member(kv, i)

    def _vision_kernel(self, members: list[_Observing]) -> None:
        from vlatime.components.policies.batched import embed_many

        emb, t0, t1 = self._timed(lambda: embed_many(self.policy, [m.obs for m in members]))
        n = self.spec.images
        for i, m in enumerate(members):
            m.spans.add("vision", t0, t1)
            m.out = emb[i * n : (i + 1) * n]

    def _prefix_kernel(self, members: list[_Observing]) -> None:
        import torch

        from vlatime.components.policies.batched import member, prefix_many

        emb = torch.cat([m.embeddings for m in members])
        kv, t0, t1 = self._timed(lambda: prefix_many(self.policy, emb, [m.obs for m in members]))
        for i, m in enumerate(members):
            m.spans.add("observe", t0, t1)
            m.out = member(kv, i)

    def _predictor_kernel(self, members: list[_Predicting]) -> None:
        import torch

        from vlatime.components.policies.batched import predictor_many

        first = torch.cat([m.first.reshape(1, *m.first.shape[-2:]) for m in members])
        pending = torch.cat([m.pending.view(1, -1) for m in members])
        (delta, norm), t0, t1 = self._timed(lambda: predictor_many(self.policy, first, pending))
        for i, m in enumerate(members):
            m.spans.add("predictor", t0, t1)
            m.out = (delta[i : i + 1], norm[i : i + 1])

    def _step_all(self, kind: str, members: list, step) -> None:
        """One step of every member: `step(x, ts, dts, kv)` on their stacked inputs; each
        member's `generate` span, its row back (`advance`)."""
        import torch

        def run():
            kv = self._stack(kind, members)
            x = torch.cat([m.held(m.x) if isinstance(m, _Chunk) else m.x for m in members])
            return step(x, [m.i / m.n for m in members], [1.0 / m.n for m in members], kv)

        out, t0, t1 = self._timed(run)
        for j, m in enumerate(members):
            m.spans.add("generate", t0, t1)
            m.i += 1
            self._advance(m, out, j)

    def _advance(self, m, out, j: int) -> None:
        if isinstance(m, _Streaming):
            a, x = out
            m.x = x[j : j + 1]
            frame = {"actions": self._rows(self.normalizer.unnormalize(a[j : j + 1].float()).view(1, -1))}
            frame["index"] = m.i - 1
            if m.i == 1 and m.saliency is not None:
                frame["vlatime/saliency"] = m.saliency
            m.emit(frame)
            m.stopped = m.cancelled()
            return
        x = out[j : j + 1]
        m.x = m.held(x) if isinstance(m, _Chunk) and m.finished() else x

    def _chunk_kernel(self, members: list[_Chunk]) -> None:
        from vlatime.components.policies.batched import chunk_step_many

        self._step_all("expert_step_chunk", members, lambda *a: chunk_step_many(self.policy, *a))

    def _guided_kernel(self, members: list[_Guided]) -> None:
        import torch

        from vlatime.components.policies.batched import guided_step_many

        prev = torch.cat([m.prev for m in members])
        weights = torch.stack([m.weights.to(prev.device) for m in members])
        self._step_all("guided_step", members, lambda *a: guided_step_many(self.policy, *a, prev, weights))

    def _afm_kernel(self, members: list[_Streaming]) -> None:
        from vlatime.components.policies.batched import afm_step_many

        self._step_all("expert_step", members, lambda *a: afm_step_many(self.policy, *a))


def jobs_for(policy, lanes) -> Jobs:
    """The jobs of `policy` on `lanes`: batched on batching lanes, else the FIFO lane's."""
    return BatchedJobs(policy, lanes) if isinstance(lanes, BatchLanes) else Jobs(policy, lanes)
