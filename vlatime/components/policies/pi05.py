"""pi0.5 (openpi `pi05_libero`) at configurable size.

Observe is PaliGemma's prefix pass (SigLIP on each image, Gemma over image and
text tokens, bidirectional as in openpi) and yields one KV cache per layer.
The action expert is a Gemma whose layer l attends to layer l of that cache.
pi0.5 feeds the flow time through adaptive RMSNorm: each norm's scale, shift
and a residual gate come from a linear map of the time embedding. Stock
transformers has no such norm, so the expert's decoder layers are driven here
with `AdaRMSNorm` in place of their RMSNorms; attention and MLP are
transformers' own Gemma modules.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from vlatime.components.policies import register
from vlatime.components.policies.flow import sincos_time
from vlatime.components.policies.kv import PrefixKV
from vlatime.components.policies.policy import VLAPolicy
from vlatime.components.policies.presets import DecoderSpec, PolicySpec


def _gemma_config(d: DecoderSpec, vocab: int):
    from transformers import GemmaConfig

    return GemmaConfig(
        hidden_size=d.width,
        intermediate_size=d.mlp,
        num_hidden_layers=d.layers,
        num_attention_heads=d.heads,
        num_key_value_heads=d.kv_heads,
        head_dim=d.head_dim,
        vocab_size=vocab,
        hidden_activation="gelu_pytorch_tanh",
        attn_implementation="sdpa",
        # Experts have no vocabulary; special ids would point outside it.
        **({} if vocab > 1 else {"bos_token_id": None, "eos_token_id": None, "pad_token_id": None}),
    )


class AdaRMSNorm(nn.Module):
    """RMSNorm conditioned on the flow time: returns (normed * (1 + scale) + shift, gate)."""

    def __init__(self, dim: int, cond_dim: int, eps: float = 1e-6):
        super().__init__()
        self.eps = eps
        self.dense = nn.Linear(cond_dim, 3 * dim)

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        xf = x.float()
        normed = xf * torch.rsqrt(xf.pow(2).mean(-1, keepdim=True) + self.eps)
        scale, shift, gate = self.dense(cond).unsqueeze(1).chunk(3, dim=-1)
        return (normed * (1.0 + scale.float()) + shift.float()).type_as(x), gate


class Pi05Expert(nn.Module):
    """The Gemma action expert with pi0.5's action projections and time MLP."""

    def __init__(self, spec: PolicySpec):
        super().__init__()
        from transformers import GemmaModel

        e = spec.expert
        self.gemma = GemmaModel(_gemma_config(e, vocab=1))
        # The expert reads projected actions, never token ids.
        self.gemma.embed_tokens = None
        self.adarms = spec.adarms
        if spec.adarms:
            for layer in self.gemma.layers:
                layer.input_layernorm = AdaRMSNorm(e.width, e.width)
                layer.post_attention_layernorm = AdaRMSNorm(e.width, e.width)
            self.gemma.norm = AdaRMSNorm(e.width, e.width)
        self.action_in_proj = nn.Linear(spec.action_dim, e.width)
        self.action_out_proj = nn.Linear(e.width, spec.action_dim)
        self.time_mlp_in = nn.Linear(e.width, e.width)
        self.time_mlp_out = nn.Linear(e.width, e.width)

    def _norm(self, norm: nn.Module, h: torch.Tensor, cond: torch.Tensor):
        if self.adarms:
            return norm(h, cond)
        return norm(h), None

    def forward(self, x: torch.Tensor, t: torch.Tensor, kv: PrefixKV) -> torch.Tensor:
        width = self.action_in_proj.out_features
        dtype = self.action_in_proj.weight.dtype
        h = self.action_in_proj(x.to(dtype))
        cond = sincos_time(t, width).to(dtype)
        cond = F.silu(self.time_mlp_out(F.silu(self.time_mlp_in(cond))))
        n = h.shape[1]
        pos = (kv.next_position + torch.arange(n, device=h.device)).unsqueeze(0)
        pe = self.gemma.rotary_emb(h, pos)
        for layer in self.gemma.layers:
            y, gate = self._norm(layer.input_layernorm, h, cond)
            # Action tokens see the whole prefix and each other (no causal mask).
            y, _ = layer.self_attn(y, position_embeddings=pe, attention_mask=None, cache=kv, is_causal=False)
            h = h + (y if gate is None else y * gate)
            y, gate = self._norm(layer.post_attention_layernorm, h, cond)
            y = layer.mlp(y)
            h = h + (y if gate is None else y * gate)
        h, _ = self._norm(self.gemma.norm, h, cond)
        return self.action_out_proj(h)


@register
class Pi05(VLAPolicy):
    """PaliGemma (SigLIP + Gemma) prefix, Gemma action expert, saliency predictor."""

    name = "pi05"

    profile_note = (
        "Model: pi0.5 with 2 camera images (openpi also runs SigLIP on the masked third slot, which is left out "
        "here) and 200 prompt tokens; expert_step is one AFM expert forward (1 action token, state input), "
        "expert_step_chunk one Euler step over the 10-action chunk, guided_step one RTC step (forward + VJP "
        "through the expert), observe_vision preprocessing + SigLIP on both images (the share of observe an "
        "early observation pays before its gate), predictor the StreamingVLA saliency predictor's head alone on "
        "the first image's SigLIP embedding that observe computed (no extra ViT pass, as released)."
    )

    def __init__(self, spec: PolicySpec):
        super().__init__(spec)
        from transformers import PaliGemmaConfig, PaliGemmaModel, SiglipVisionConfig

        v = spec.vision
        vision = SiglipVisionConfig(
            hidden_size=v.width,
            intermediate_size=v.mlp,
            num_hidden_layers=v.layers,
            num_attention_heads=v.heads,
            patch_size=v.patch,
            image_size=v.image_size,
            vision_use_head=False,
            attn_implementation="sdpa",
        )
        text = _gemma_config(spec.vlm, vocab=spec.vlm.vocab)
        self.image_token_id = spec.vlm.vocab - 1
        config = PaliGemmaConfig(
            vision_config=vision,
            text_config=text,
            projection_dim=spec.vlm.width,
            hidden_size=spec.vlm.width,
            vocab_size=spec.vlm.vocab,
            image_token_index=self.image_token_id,
        )
        config._attn_implementation = "sdpa"
        self.vlm = PaliGemmaModel(config)
        self.expert = Pi05Expert(spec)

    def embed_images(self, pixels: torch.Tensor) -> torch.Tensor:
        return self.vlm.get_image_features(pixels).pooler_output

    def prefix_pass(self, embeddings: torch.Tensor, text_ids: torch.Tensor, state: torch.Tensor) -> PrefixKV:
        # pi0.5 puts the discretised state among the text tokens; no state token.
        # The prefix is fed as embeddings, so the vision tower does not run again:
        # image features as `get_image_features` projects them (unscaled), then the
        # prompt through Gemma's scaled embedding (x sqrt(width)), exactly what
        # PaliGemma's own merge puts in the image placeholders and text slots.
        # B observations: text_ids has one row each, their images' embeddings come in member order.
        img = embeddings.reshape(text_ids.shape[0], -1, self.spec.vlm.width)
        lang = self.vlm.get_input_embeddings()(text_ids)
        h = torch.cat([img.to(lang.dtype), lang], dim=1)
        # token_type_ids 0 everywhere: the whole prefix attends bidirectionally, as openpi's prefix-LM mask.
        types = torch.zeros(h.shape[:2], dtype=torch.long, device=h.device)
        out = self.vlm(inputs_embeds=h, token_type_ids=types, use_cache=True)
        # PaliGemma numbers positions from 1, so the prefix ends at position len(prefix).
        return PrefixKV.from_cache(out.cache, next_position=h.shape[1] + 1)

    def velocity(self, x: torch.Tensor, t: torch.Tensor, kv: PrefixKV) -> torch.Tensor:
        return self.expert(x, t, kv)

    def components(self):
        s = self.spec
        return {
            "vision": (
                [self.vlm.vision_tower, self.vlm.multi_modal_projector],
                {"tokens": s.images * s.vision.tokens, "per_image": s.vision.tokens},
            ),
            "vlm": ([self.vlm.language_model], {"tokens": s.prefix_tokens}),
            "expert": ([self.expert], {"tokens": s.chunk, "afm_tokens": 1, "cache_tokens": s.prefix_tokens}),
            "predictor": ([self.predictor], {"tokens": s.predictor.tokens}),
        }
