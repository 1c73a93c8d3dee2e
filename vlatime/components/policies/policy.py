"""What every VLA policy here computes, independent of its backbone.

A subclass supplies the backbone: `embed_images` (vision tower + projection),
`prefix_pass` (the language model over given image embeddings, text and state
tokens, giving a `PrefixKV`) and `velocity` (one action-expert forward against
that cache). Everything the profiler times is built from those three.

Observe is two halves, so that StreamingVLA's gate pays for vision once:
`embed` is the vision share (preprocessing and the vision encoder on every
image), `prefix_from` the language-model prefix pass over those embeddings,
and `observe` both. `saliency_from` runs only the saliency predictor's head on
the first image's embedding that `embed` computed. The three samplers
(`denoise`, `afm_actions`, `guided_denoise`) are generators that yield after
every expert forward, so one step can be run, and timed, at a time; each takes
a step count (default the model's) that sets its flow-time grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from vlatime.components.policies.flow import OffsetFreeNormalizer, rtc_guidance_weight
from vlatime.components.policies.kv import PrefixKV
from vlatime.components.policies.predictor import SaliencyPredictor, saliency_norm
from vlatime.components.policies.presets import PolicySpec


@dataclass
class Observation:
    """One observation as a robot client sends it: camera frames (uint8,
    H x W x 3), prompt token ids and the robot state."""

    frames: list[np.ndarray]
    text_ids: torch.Tensor
    state: torch.Tensor


class VLAPolicy(nn.Module):
    """A VLA policy at one preset: observe, the expert's samplers, the saliency predictor."""

    name: str = ""
    """The model name the subclass is registered under (`policies.register`), one of `presets.MODELS`."""
    spec: PolicySpec
    profile_note: str = ""
    """What a measured profile of this policy should say about how its stages map to the model."""

    def __init__(self, spec: PolicySpec):
        super().__init__()
        self.spec = spec
        self.predictor = SaliencyPredictor(spec.predictor)

    # -- supplied by the backbone -------------------------------------------------
    def embed_images(self, pixels: torch.Tensor) -> torch.Tensor:
        """(n, 3, S, S) pixels in [-1, 1] -> (n, tokens per image, VLM width)."""
        raise NotImplementedError

    def prefix_pass(self, embeddings: torch.Tensor, text_ids: torch.Tensor, state: torch.Tensor) -> PrefixKV:
        """The language-model prefix pass over image embeddings (n, tokens, width) from
        `embed_images`, prompt ids (B, text_tokens) and the state (B, action_dim):
        never runs the vision tower. B observations (`batched.prefix_many`) give a
        cache of B rows, their n = B x images embeddings in member order."""
        raise NotImplementedError

    def velocity(self, x: torch.Tensor, t: torch.Tensor, kv: PrefixKV) -> torch.Tensor:
        """Flow velocity for action tokens `x` (B, n, action_dim) at flow times `t` (B,)."""
        raise NotImplementedError

    def components(self) -> dict[str, tuple[list[nn.Module], dict[str, int]]]:
        """Named parts with their modules and token counts, for `describe`."""
        raise NotImplementedError

    # -- shared -------------------------------------------------------------------
    @property
    def device(self) -> torch.device:
        return next(self.parameters()).device

    @property
    def dtype(self) -> torch.dtype:
        return next(self.parameters()).dtype

    def example_observation(self, seed: int = 0, frame_size: int | None = None) -> Observation:
        """Random frames and random prompt ids of the right vocabulary and length."""
        rng = np.random.default_rng(seed)
        size = frame_size or self.spec.vision.image_size
        frames = [rng.integers(0, 256, (size, size, 3), dtype=np.uint8) for _ in range(self.spec.images)]
        g = torch.Generator().manual_seed(seed)
        # Keep the last id free: PaliGemma uses it as the image placeholder.
        text_ids = torch.randint(0, self.spec.vlm.vocab - 1, (1, self.spec.text_tokens), generator=g)
        state = torch.randn(1, self.spec.action_dim, generator=g)
        return Observation(frames, text_ids, state)

    def preprocess(self, frames: list[np.ndarray]) -> torch.Tensor:
        """Camera frames -> model pixels: [-1, 1], resized to the encoder's input size."""
        x = torch.from_numpy(np.stack(frames)).to(self.device).permute(0, 3, 1, 2).float()
        x = x * (2.0 / 255.0) - 1.0
        s = self.spec.vision.image_size
        if x.shape[-2:] != (s, s):
            x = F.interpolate(x, size=(s, s), mode="bilinear", align_corners=False, antialias=True)
        return x.to(self.dtype)

    @torch.no_grad()
    def embed(self, obs: Observation) -> torch.Tensor:
        """The vision share of observe: preprocessing and the vision encoder on
        every image; (images, tokens per image, VLM width)."""
        return self.embed_images(self.preprocess(obs.frames))

    @torch.no_grad()
    def prefix_from(self, embeddings: torch.Tensor, text_ids: torch.Tensor, state: torch.Tensor) -> PrefixKV:
        """The rest of observe: the language-model prefix pass over the vision
        embeddings `embed` gave, the prompt ids and the robot state."""
        return self.prefix_pass(
            embeddings.to(self.device, self.dtype), text_ids.to(self.device), state.to(self.device, self.dtype)
        )

    def observe(self, obs: Observation) -> PrefixKV:
        """Preprocessing, the vision encoder and the VLM prefix pass: the KV cache the expert reads."""
        return self.prefix_from(self.embed(obs), obs.text_ids, obs.state)

    def initial_noise(self, seed: int = 0, tokens: int | None = None) -> torch.Tensor:
        g = torch.Generator().manual_seed(seed)
        n = self.spec.chunk if tokens is None else tokens
        return torch.randn(1, n, self.spec.action_dim, generator=g).to(self.device, self.dtype)

    def _times(self, t: float) -> torch.Tensor:
        return torch.full((1,), float(t), device=self.device, dtype=torch.float32)

    @torch.no_grad()
    def chunk_step(self, x: torch.Tensor, t: float, kv: PrefixKV, dt: float | None = None) -> torch.Tensor:
        """One Euler step of chunk flow matching over all `chunk` action tokens
        (`dt` defaults to 1 / denoise_steps)."""
        dt = 1.0 / self.spec.denoise_steps if dt is None else dt
        return x + dt * self.velocity(x, self._times(t), kv)

    @torch.no_grad()
    def denoise(
        self,
        kv: PrefixKV,
        noise: torch.Tensor | None = None,
        steps: int | None = None,
        prefix: torch.Tensor | None = None,
        frozen: int = 0,
    ) -> Iterator[torch.Tensor]:
        """Chunk flow matching one Euler step at a time: yields the chunk after
        each of the `steps` (default `denoise_steps`) steps; the last is the generated chunk.

        With `prefix` (1, chunk, action_dim), the chunk's first `frozen` actions
        are held at it, clean, before every step and after the last: how a model
        trained with action-prefix conditioning infers (training-time RTC; the
        trained model also reads those actions' flow time as 1, which an
        untrained one cannot tell apart)."""
        x = self.initial_noise() if noise is None else noise
        n = self.spec.denoise_steps if steps is None else steps
        held = prefix is not None and frozen > 0
        for i in range(n):
            if held:
                x = torch.cat([prefix[:, :frozen], x[:, frozen:]], dim=1)
            x = self.chunk_step(x, i / n, kv, 1.0 / n)
            if held and i == n - 1:
                x = torch.cat([prefix[:, :frozen], x[:, frozen:]], dim=1)
            yield x

    def generate_chunk(self, kv: PrefixKV, noise: torch.Tensor | None = None, steps: int | None = None) -> torch.Tensor:
        """`steps` (default `denoise_steps`) Euler steps from noise to a chunk (1, chunk, action_dim)."""
        for x in self.denoise(kv, noise, steps):  # noqa: B007 (the last step is the chunk)
            pass
        return x

    @torch.no_grad()
    def afm_step(
        self, x: torch.Tensor, t: float, kv: PrefixKV, dt: float | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """One AFM step: the expert reads the (normalised) action-space state `x`
        (1, 1, action_dim) and gives a velocity v; the action is a = v * dt
        (`dt` defaults to 1 / chunk) and the next state x + a. Returns (a, next state)."""
        dt = 1.0 / self.spec.chunk if dt is None else dt
        a = dt * self.velocity(x, self._times(t), kv)
        return a, x + a

    @torch.no_grad()
    def afm_actions(
        self, kv: PrefixKV, state: torch.Tensor, normalizer: OffsetFreeNormalizer, steps: int | None = None
    ):
        """Stream one action per expert forward from robot state `state` (1, action_dim),
        in raw units, `steps` of them (default `chunk`, StreamingVLA's action
        horizon, dt = 1 / steps): yields (action, state after it)."""
        n = self.spec.chunk if steps is None else steps
        x = normalizer.normalize(state.to(self.device, torch.float32)).to(self.dtype).view(1, 1, -1)
        for i in range(n):
            a, x = self.afm_step(x, i / n, kv, 1.0 / n)
            yield normalizer.unnormalize(a.float()).view(1, -1), normalizer.unnormalize(x.float()).view(1, -1)

    def guided_step(
        self,
        x: torch.Tensor,
        t: float,
        kv: PrefixKV,
        previous: torch.Tensor,
        weights: torch.Tensor,
        dt: float | None = None,
    ) -> torch.Tensor:
        """One RTC denoising step: the expert forward, the predicted final chunk
        x1 = x + (1 - t) v, and a vector-Jacobian product pulling x1 towards the
        previous chunk where `weights` (chunk,) says it must match."""
        dt = 1.0 / self.spec.denoise_steps if dt is None else dt
        with torch.enable_grad():
            xg = x.detach().requires_grad_(True)
            v = self.velocity(xg, self._times(t), kv)
            x1 = xg + (1.0 - t) * v
            err = (previous - x1) * weights.view(1, -1, 1).to(x1.dtype)
            (correction,) = torch.autograd.grad(x1, xg, grad_outputs=err)
        v_guided = v.detach() + rtc_guidance_weight(t) * correction
        return (x + dt * v_guided).detach()

    def guided_denoise(
        self,
        kv: PrefixKV,
        noise: torch.Tensor,
        previous: torch.Tensor,
        weights: torch.Tensor,
        steps: int | None = None,
    ) -> Iterator[torch.Tensor]:
        """RTC's generation one guided step at a time: yields the chunk after each
        of the `steps` (default `denoise_steps`) steps, pulled towards `previous` where `weights` says."""
        x = noise
        n = self.spec.denoise_steps if steps is None else steps
        for i in range(n):
            x = self.guided_step(x, i / n, kv, previous, weights, 1.0 / n)
            yield x

    @torch.no_grad()
    def saliency_from(
        self, image_embedding: torch.Tensor, pending_action_sum: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The saliency predictor's head alone on the first image's embedding
        (1, tokens, width), as `embed` computed it, and the pending actions' sum
        (predictor action_dim): returns (predicted embedding change, its L2 norm).
        As in StreamingVLA there is no extra vision pass."""
        emb = image_embedding.to(self.device, self.dtype).reshape(1, *image_embedding.shape[-2:])
        delta = self.predictor(emb, pending_action_sum.to(self.device, self.dtype).view(1, -1))
        return delta, saliency_norm(delta)
