"""Batched passes: one forward over B members' inputs, for a server that batches robots.

Every function here is one model pass over a batch of B members (robots),
each with its own inputs, where `VLAPolicy`'s own methods take one:

- `embed_many`: the vision share of observe over every image of B observations;
- `prefix_many`: the language-model prefix pass over B observations' embeddings,
  prompts and states: one `PrefixKV` whose tensors have B rows;
- `predictor_many`: the saliency predictor's head over B first-image embeddings;
- `chunk_step_many`, `afm_step_many`, `guided_step_many`: one expert forward
  over B members' action tokens against B KV caches, each member at its own
  flow time with its own step size, as `chunk_step`, `afm_step` and
  `guided_step` compute it for one.

A member's KV cache is a row of a batched one (`member`), and B members'
caches become one batch again with `stack`; weights are read once per pass,
while the activations and the caches have B rows. The members of one batch
share the prefix length (one model, one prompt length, one image count), so
the expert's rotary positions are the same for all of them.

Step sizes and flow times are float32 per member, and each update is
rounded to the model's dtype once, as a python float scalar is in the
single-member methods.
"""

from __future__ import annotations

from typing import Sequence

import torch

from vlatime.components.policies.flow import rtc_guidance_weight
from vlatime.components.policies.kv import PrefixKV
from vlatime.components.policies.policy import Observation, VLAPolicy
from vlatime.components.policies.predictor import saliency_norm


@torch.no_grad()
def embed_many(policy: VLAPolicy, observations: Sequence[Observation]) -> torch.Tensor:
    """Preprocessing and the vision encoder on every image of every observation:
    (B x images, tokens per image, width), the members' images in order."""
    frames = [f for o in observations for f in o.frames]
    return policy.embed_images(policy.preprocess(frames))


@torch.no_grad()
def prefix_many(policy: VLAPolicy, embeddings: torch.Tensor, observations: Sequence[Observation]) -> PrefixKV:
    """The prefix pass over B observations' embeddings (`embed_many`'s layout), prompts and
    states: a cache with B rows."""
    text = torch.cat([o.text_ids for o in observations])
    state = torch.cat([o.state for o in observations])
    return policy.prefix_from(embeddings, text, state)


@torch.no_grad()
def predictor_many(
    policy: VLAPolicy, first_images: torch.Tensor, pending: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The predictor's head over B first-image embeddings (B, tokens, width) and pending
    action sums (B, action_dim): (the predicted changes, their norms (B,))."""
    emb = first_images.to(policy.device, policy.dtype)
    delta = policy.predictor(emb, pending.to(policy.device, policy.dtype))
    return delta, saliency_norm(delta)


def member(kv: PrefixKV, i: int) -> PrefixKV:
    """Row i of a batched cache, as a cache of its own (views, no copy)."""
    return PrefixKV([k[i : i + 1] for k in kv.keys], [v[i : i + 1] for v in kv.values], kv.next_position)


def split(kv: PrefixKV) -> list[PrefixKV]:
    """Every row of a batched cache."""
    return [member(kv, i) for i in range(kv.keys[0].shape[0])]


def stack(kvs: Sequence[PrefixKV]) -> PrefixKV:
    """B members' caches as one batch (a lone cache as it is)."""
    if len(kvs) == 1:
        return kvs[0]
    positions = {kv.next_position for kv in kvs}
    if len(positions) != 1:
        raise ValueError(f"caches of different prefix lengths cannot batch: {sorted(positions)}")
    layers = range(kvs[0].layers)
    keys = [torch.cat([kv.keys[layer] for kv in kvs]) for layer in layers]
    values = [torch.cat([kv.values[layer] for kv in kvs]) for layer in layers]
    return PrefixKV(keys, values, positions.pop())


def _column(policy: VLAPolicy, xs: Sequence[float]) -> torch.Tensor:
    """Per-member scalars as float32 (B, 1, 1), to broadcast over a member's tokens."""
    return torch.tensor([float(x) for x in xs], dtype=torch.float32, device=policy.device).view(-1, 1, 1)


def _times(policy: VLAPolicy, ts: Sequence[float]) -> torch.Tensor:
    return torch.tensor([float(t) for t in ts], dtype=torch.float32, device=policy.device)


@torch.no_grad()
def chunk_step_many(
    policy: VLAPolicy, x: torch.Tensor, ts: Sequence[float], dts: Sequence[float], kv: PrefixKV
) -> torch.Tensor:
    """One Euler step for B members: x (B, chunk, action_dim), member i at flow time ts[i]
    with step dts[i]; returns x + dt * v."""
    v = policy.velocity(x, _times(policy, ts), kv)
    return x + (_column(policy, dts) * v.float()).to(x.dtype)


@torch.no_grad()
def afm_step_many(
    policy: VLAPolicy, x: torch.Tensor, ts: Sequence[float], dts: Sequence[float], kv: PrefixKV
) -> tuple[torch.Tensor, torch.Tensor]:
    """One AFM step for B members: x (B, 1, action_dim) their normalised states; returns
    (the actions a = v * dt, the next states x + a)."""
    v = policy.velocity(x, _times(policy, ts), kv)
    a = (_column(policy, dts) * v.float()).to(x.dtype)
    return a, x + a


def guided_step_many(
    policy: VLAPolicy,
    x: torch.Tensor,
    ts: Sequence[float],
    dts: Sequence[float],
    kv: PrefixKV,
    previous: torch.Tensor,
    weights: torch.Tensor,
) -> torch.Tensor:
    """One RTC step for B members (forward and vector-Jacobian product): previous
    (B, chunk, action_dim) each member's left-over, weights (B, chunk) its prefix mask.
    The members' rows are independent, so one backward gives every member its own correction."""
    left = _column(policy, [1.0 - float(t) for t in ts])  # 1 - t in double first, as the scalar is
    with torch.enable_grad():
        xg = x.detach().requires_grad_(True)
        v = policy.velocity(xg, _times(policy, ts), kv)
        x1 = xg + (left * v.float()).to(v.dtype)
        err = (previous - x1) * weights.unsqueeze(-1).to(x1.dtype)
        (correction,) = torch.autograd.grad(x1, xg, grad_outputs=err)
    w = _column(policy, [rtc_guidance_weight(float(s)) for s in ts])
    v_guided = v.detach() + (w * correction.float()).to(v.dtype)
    return (x + (_column(policy, dts) * v_guided.float()).to(x.dtype)).detach()
