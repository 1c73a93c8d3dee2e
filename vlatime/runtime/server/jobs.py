"""The server's jobs on the real model, each piece on its accelerator lane.

A job is split into the pieces the simulator queues on its accelerator
(`vlatime.simulate.server`): observe, then the generation, each queued on its
lane on its own, so another connection's piece can run between them, as in
the simulated FIFO. Every piece records its spans:

- `vision`: preprocessing and the vision encoder on every image (`policy.embed`);
- `observe`: the language-model prefix pass over those embeddings (`prefix_from`);
  a job's observe is its `vision` span plus its `observe` span, back to back;
- `predictor`: the saliency predictor's head (`saliency_from`);
- `generate`: one span per Euler step, per RTC guided step, or per AFM forward.

Replies carry the first `action_dim` (7, LIBERO's) dimensions of the model's
action rows, as float32.
"""

from __future__ import annotations

import itertools
import time
from typing import TYPE_CHECKING, Callable, Iterator, TypeVar

import numpy as np

from vlatime.runtime.server.lane import LaneClosed, Lanes, Spans
from vlatime.runtime.server.requests import Request

if TYPE_CHECKING:
    import torch

    from vlatime.components.policies.kv import PrefixKV
    from vlatime.components.policies.policy import Observation, VLAPolicy

LIBERO_ACTION_DIM = 7
T = TypeVar("T")

Emit = Callable[[dict], None]
"""Hands one reply frame's payload to the connection, which sends it."""


def prompt_ids(prompt: str, state: np.ndarray, text_tokens: int, vocab: int, state_in_text: bool) -> np.ndarray:
    """Token ids for the prompt, with no tokenizer (none can be downloaded):
    its UTF-8 bytes, and for pi0.5, which carries the state in its text, the
    state discretised into 256 bins over [-1, 1] (as openpi), cut or padded
    with 0 to the model's `text_tokens`. Ids stay below the last one, the image
    placeholder."""
    ids = list(prompt.encode("utf-8"))
    if state_in_text:
        ids += list(np.digitize(np.clip(state, -1.0, 1.0), np.linspace(-1.0, 1.0, 257)[1:-1]))
    out = np.zeros(text_tokens, dtype=np.int64)
    ids = np.asarray(ids[:text_tokens], dtype=np.int64) % max(vocab - 1, 1)
    out[: ids.size] = ids
    return out


class Jobs:
    """The protocol's jobs (chunk, guided chunk, stream) on one policy and its lanes."""

    def __init__(self, policy: VLAPolicy, lanes: Lanes, action_dim: int = LIBERO_ACTION_DIM):
        import torch

        from vlatime.components.policies.flow import OffsetFreeNormalizer

        self.policy, self.lanes = policy, lanes
        self.spec = policy.spec
        self.action_dim = min(action_dim, self.spec.action_dim)
        d = self.spec.action_dim
        # AFM's offset-free normalisation over a [-1, 1] range, as the profiler's expert_step.
        self.normalizer = OffsetFreeNormalizer(-torch.ones(d), torch.ones(d))
        self.sync: Callable[[], None] = torch.cuda.synchronize if policy.device.type == "cuda" else (lambda: None)
        self._seeds = itertools.count()

    # -- inputs ---------------------------------------------------------------------------
    def observation(self, req: Request) -> Observation:
        """The request's frames, prompt ids and state in the model's shapes."""
        import torch

        from vlatime.components.policies.policy import Observation

        s = self.spec
        state = np.zeros(s.action_dim, dtype=np.float32)
        n = min(s.action_dim, req.state.size)
        state[:n] = req.state[:n]
        ids = prompt_ids(req.prompt, req.state, s.text_tokens, s.vlm.vocab, state_in_text=s.state_tokens == 0)
        frames = (req.frames * s.images)[: s.images]
        return Observation(frames, torch.from_numpy(ids).view(1, -1), torch.from_numpy(state).view(1, -1))

    def _rows(self, x: torch.Tensor) -> np.ndarray:
        """Model action rows -> float32 (rows, action_dim) for the wire."""
        return np.ascontiguousarray(
            x.detach().float().cpu().numpy().reshape(-1, self.spec.action_dim)[:, : self.action_dim], dtype=np.float32
        )

    # -- pieces (each a hook `BatchedJobs` runs on its batching lanes instead) -------------
    def _observe(self, obs: Observation, spans: Spans) -> PrefixKV:
        """Observe as one lane piece: the vision span, then the prefix pass."""
        p = self.policy

        def work():
            emb = spans.timed("vision", lambda: p.embed(obs), self.sync)
            return spans.timed("observe", lambda: p.prefix_from(emb, obs.text_ids, obs.state), self.sync)

        return self.lanes["observe"].run(work, spans)

    def _generate(self, steps, spans: Spans) -> torch.Tensor:
        """Run a sampler to its end as one lane piece, one generate span per step."""

        def work():
            x = None
            for t0, x in _stamped(steps()):  # noqa: B007 (the last step is the chunk)
                self.sync()
                spans.add("generate", t0, time.monotonic_ns())
                self._check_open()
            return x

        return self.lanes["generate"].run(work, spans)

    # -- jobs -----------------------------------------------------------------------------
    def chunk(self, req: Request, spans: Spans) -> dict:
        """Observe, then `steps` Euler steps: {"actions": (chunk, action_dim)};
        with a frozen prefix (`PREV`, `FROZEN`) the chunk starts with it."""
        p = self.policy
        kv = self._observe(self.observation(req), spans)
        noise = p.initial_noise(next(self._seeds))
        prefix = self._aligned(req.prev) if req.prev is not None and req.frozen > 0 else None
        return {"actions": self._rows(self._denoise(kv, noise, req.steps, prefix, req.frozen, spans))}

    def _denoise(self, kv, noise, steps, prefix, frozen: int, spans: Spans) -> torch.Tensor:
        """A chunk's Euler steps, with a frozen prefix or without."""
        return self._generate(lambda: self.policy.denoise(kv, noise, steps, prefix, frozen), spans)

    def _aligned(self, prev: np.ndarray) -> torch.Tensor:
        """A previous chunk's rows as the model's (1, chunk, action_dim) input."""
        import torch

        p, s = self.policy, self.spec
        out = torch.zeros(1, s.chunk, s.action_dim)
        out[0, :, : prev.shape[1]] = torch.from_numpy(prev)
        return out.to(p.device, p.dtype)

    def guided_chunk(self, req: Request, spans: Spans) -> dict:
        """Observe, then `steps` RTC guided steps (forward + VJP) pulling the
        chunk towards the previous one's left-over, weighted by RTC's prefix mask."""

        from vlatime.components.policies.flow import rtc_prefix_weights

        p, s = self.policy, self.spec
        kv = self._observe(self.observation(req), spans)
        prev = self._aligned(req.prev)
        overlap = s.chunk if req.overlap is None else req.overlap
        weights = rtc_prefix_weights(s.chunk, req.frozen, overlap, device=p.device)
        noise = p.initial_noise(next(self._seeds))
        return {"actions": self._rows(self._guided(kv, noise, prev, weights, req.steps, spans))}

    def _guided(self, kv, noise, prev, weights, steps, spans: Spans) -> torch.Tensor:
        """A chunk's RTC guided steps."""
        return self._generate(lambda: self.policy.guided_denoise(kv, noise, prev, weights, steps), spans)

    def stream(self, req: Request, spans: Spans, emit: Emit, cancelled: Callable[[], bool]) -> None:
        """StreamingVLA: (gate), observe, then `h` AFM forwards, emitting one
        frame per action as soon as it exists; a declined gate emits one
        `norm_exceeded` frame instead. Stops early once `cancelled()`."""
        obs = self.observation(req)
        saliency = None
        if req.gate is not None:
            kv, saliency = self._gated_observe(obs, req, spans)
            if kv is None:
                emit({"norm_exceeded": True, "vlatime/saliency": saliency})
                return
        else:
            kv = self._observe(obs, spans)
        h = req.h or self.spec.chunk
        self._stream_actions(kv, obs, h, spans, emit, cancelled, saliency)

    def _stream_actions(self, kv, obs: Observation, h: int, spans: Spans, emit: Emit, cancelled, saliency) -> None:
        """The stream's `h` AFM forwards, as one lane piece."""
        self.lanes["generate"].run(lambda: self._afm(kv, obs, h, spans, emit, cancelled, saliency), spans)

    def _gated_observe(self, obs: Observation, req: Request, spans: Spans):
        """The gate: vision share, predictor head on the first image's embedding;
        if the saliency is at most eta, the prefix pass over the embeddings, the
        first image's moved by the predicted change (as StreamingVLA's
        embed_prefix). Returns (KV cache or None when declined, saliency)."""
        import torch

        s = self.spec
        pending = torch.zeros(1, s.predictor.action_dim)
        k = min(s.predictor.action_dim, req.gate.pending_sum.size)
        pending[0, :k] = torch.from_numpy(req.gate.pending_sum[:k])
        emb = self._vision(obs, spans)
        delta, norm = self._predict(emb[:1], pending, spans)
        saliency = float(norm[0])
        if saliency > req.gate.eta:
            return None, saliency
        moved = emb.clone()
        moved[0] = moved[0] + delta[0].to(moved.dtype)
        return self._prefix(moved, obs, spans), saliency

    def _vision(self, obs: Observation, spans: Spans) -> torch.Tensor:
        """The vision share of observe, as one lane piece."""
        p = self.policy
        return self.lanes["observe"].run(lambda: spans.timed("vision", lambda: p.embed(obs), self.sync), spans)

    def _predict(self, first: torch.Tensor, pending: torch.Tensor, spans: Spans):
        """The predictor's head on the first image's embedding, as one lane piece."""
        p = self.policy
        return self.lanes["predictor"].run(
            lambda: spans.timed("predictor", lambda: p.saliency_from(first, pending), self.sync), spans
        )

    def _prefix(self, embeddings: torch.Tensor, obs: Observation, spans: Spans) -> PrefixKV:
        """The prefix pass over given embeddings (a gated observation's), as one lane piece."""
        p = self.policy
        return self.lanes["observe"].run(
            lambda: spans.timed("observe", lambda: p.prefix_from(embeddings, obs.text_ids, obs.state), self.sync),
            spans,
        )

    def _afm(self, kv, obs: Observation, h: int, spans: Spans, emit: Emit, cancelled, saliency) -> None:
        """`h` AFM forwards on the generate lane, each action emitted at once."""
        sampler = self.policy.afm_actions(kv, obs.state, self.normalizer, steps=h)
        for i, (t0, (a, _)) in enumerate(_stamped(sampler)):
            self.sync()
            spans.add("generate", t0, time.monotonic_ns())
            frame = {"actions": self._rows(a), "index": i}
            if i == 0 and saliency is not None:
                frame["vlatime/saliency"] = saliency
            emit(frame)
            if cancelled():
                return
            self._check_open()

    def _check_open(self) -> None:
        """Between two steps: stop the piece if the server is stopping."""
        if self.lanes.closing.is_set():
            raise LaneClosed("the server is stopping")


def _stamped(sampler: Iterator[T]) -> Iterator[tuple[int, T]]:
    """The sampler's items, each with the monotonic_ns at which computing it began."""
    it = iter(sampler)
    while True:
        t0 = time.monotonic_ns()
        try:
            x = next(it)
        except StopIteration:
            return
        yield t0, x
