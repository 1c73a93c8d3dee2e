"""SmolVLA (lerobot) at configurable size.

The backbone is SmolVLM2 (SigLIP at 512 x 512 with a pixel-shuffle connector
to 64 tokens per image, a Llama text decoder cut to its first 16 layers). The
prefix holds the images, the prompt and one state token; image and prompt
tokens attend to each other, the state token attends to everything before it.
The expert is a narrower Llama (0.75 x width): every second layer (0, 2, ...)
attends jointly to the prefix cache and its own tokens, the others only
cross-attend to the prefix, projecting the cached keys and values through
their own k/v projections, as lerobot's `SmolVLMWithExpertModel`.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from vlatime.components.policies import register
from vlatime.components.policies.flow import sincos_time
from vlatime.components.policies.kv import PrefixKV, RecordingKV
from vlatime.components.policies.policy import VLAPolicy
from vlatime.components.policies.presets import DecoderSpec, PolicySpec


def _llama_config(d: DecoderSpec, vocab: int):
    from transformers import LlamaConfig

    return LlamaConfig(
        hidden_size=d.width,
        intermediate_size=d.mlp,
        num_hidden_layers=d.layers,
        num_attention_heads=d.heads,
        num_key_value_heads=d.kv_heads,
        head_dim=d.head_dim,
        vocab_size=vocab,
        rope_theta=100_000.0,
        rms_norm_eps=1e-5,
        attn_implementation="sdpa",
        # Experts have no vocabulary; special ids would point outside it.
        **({} if vocab > 1 else {"bos_token_id": None, "eos_token_id": None, "pad_token_id": None}),
    )


def _rotate_half(x):
    a, b = x.chunk(2, dim=-1)
    return torch.cat([-b, a], dim=-1)


class SmolVLAExpert(nn.Module):
    def __init__(self, spec: PolicySpec):
        super().__init__()
        from transformers import LlamaModel

        e, vlm = spec.expert, spec.vlm
        self.every = spec.cross_attn_every
        self.llama = LlamaModel(_llama_config(e, vocab=1))
        self.llama.embed_tokens = None
        vlm_kv = vlm.kv_heads * vlm.head_dim
        for i, layer in enumerate(self.llama.layers):
            if not self.joint(i):
                layer.self_attn.k_proj = nn.Linear(vlm_kv, e.kv_heads * e.head_dim, bias=False)
                layer.self_attn.v_proj = nn.Linear(vlm_kv, e.kv_heads * e.head_dim, bias=False)
        self.action_in_proj = nn.Linear(spec.action_dim, e.width)
        self.action_out_proj = nn.Linear(e.width, spec.action_dim)
        self.action_time_mlp_in = nn.Linear(2 * e.width, e.width)
        self.action_time_mlp_out = nn.Linear(e.width, e.width)

    def joint(self, i: int) -> bool:
        return self.every <= 0 or i % self.every == 0

    def _cross(self, attn, y: torch.Tensor, pe, kv: PrefixKV, i: int) -> torch.Tensor:
        b, n, _ = y.shape
        hd = attn.head_dim
        q = attn.q_proj(y).view(b, n, -1, hd).transpose(1, 2)
        cos, sin = pe
        q = q * cos.unsqueeze(1) + _rotate_half(q) * sin.unsqueeze(1)
        pk, pv = kv.keys[i], kv.values[i]
        L = pk.shape[-2]
        k = attn.k_proj(pk.transpose(1, 2).reshape(b, L, -1)).view(b, L, -1, hd).transpose(1, 2)
        v = attn.v_proj(pv.transpose(1, 2).reshape(b, L, -1)).view(b, L, -1, hd).transpose(1, 2)
        out = F.scaled_dot_product_attention(q, k, v, enable_gqa=q.shape[1] != k.shape[1])
        return attn.o_proj(out.transpose(1, 2).reshape(b, n, -1))

    def forward(self, x: torch.Tensor, t: torch.Tensor, kv: PrefixKV) -> torch.Tensor:
        width = self.action_in_proj.out_features
        dtype = self.action_in_proj.weight.dtype
        h = self.action_in_proj(x.to(dtype))
        n = h.shape[1]
        temb = sincos_time(t, width).to(dtype)[:, None, :].expand(-1, n, -1)
        h = self.action_time_mlp_out(F.silu(self.action_time_mlp_in(torch.cat([h, temb], dim=-1))))
        pos = (kv.next_position + torch.arange(n, device=h.device)).unsqueeze(0)
        pe = self.llama.rotary_emb(h, pos)
        for i, layer in enumerate(self.llama.layers):
            y = layer.input_layernorm(h)
            if self.joint(i):
                y, _ = layer.self_attn(y, position_embeddings=pe, attention_mask=None, cache=kv, is_causal=False)
            else:
                y = self._cross(layer.self_attn, y, pe, kv, i)
            h = h + y
            h = h + layer.mlp(layer.post_attention_layernorm(h))
        return self.action_out_proj(self.llama.norm(h))


@register
class SmolVLA(VLAPolicy):
    """SmolVLM2 prefix (16 layers), narrower Llama expert, saliency predictor."""

    name = "smolvla"

    profile_note = (
        "Model: SmolVLA with 2 camera images at 512x512 (64 tokens each), 48 prompt tokens and 1 state token; "
        "expert_step_chunk is one flow step over the 50-action chunk (SmolVLA's own generation, 10 steps); "
        "expert_step is a one-token forward of the same expert, what AFM stepping would cost, which SmolVLA "
        "itself does not do; observe_vision is preprocessing + SigLIP + connector on both images; predictor is "
        "StreamingVLA's predictor head alone, sized to SmolVLM's 64 x 960 image embedding, on the first image's "
        "embedding that observe computed."
    )

    def __init__(self, spec: PolicySpec):
        super().__init__(spec)
        from transformers import SmolVLMConfig, SmolVLMModel

        v = spec.vision
        vision = dict(
            hidden_size=v.width,
            intermediate_size=v.mlp,
            num_hidden_layers=v.layers,
            num_attention_heads=v.heads,
            patch_size=v.patch,
            image_size=v.image_size,
        )
        text = _llama_config(spec.vlm, vocab=spec.vlm.vocab)
        config = SmolVLMConfig(
            vision_config=vision, text_config=text, scale_factor=v.pixel_shuffle, image_token_id=spec.vlm.vocab - 1
        )
        config._attn_implementation = "sdpa"
        config.vision_config._attn_implementation = "sdpa"
        # Built with the 16 kept layers directly: the same parameters as cutting
        # the 32-layer SmolVLM2, without allocating the discarded half.
        self.vlm = SmolVLMModel(config)
        self.state_proj = nn.Linear(spec.action_dim, spec.vlm.width)
        self.expert = SmolVLAExpert(spec)

    def embed_images(self, pixels: torch.Tensor) -> torch.Tensor:
        hidden = self.vlm.vision_model(pixel_values=pixels).last_hidden_state
        return self.vlm.connector(hidden)

    def prefix_pass(self, embeddings: torch.Tensor, text_ids: torch.Tensor, state: torch.Tensor) -> PrefixKV:
        text_model = self.vlm.text_model
        b = text_ids.shape[0]  # B observations, their images' embeddings in member order
        img = embeddings.reshape(b, -1, self.spec.vlm.width)
        lang = text_model.embed_tokens(text_ids)
        lang = lang * math.sqrt(lang.shape[-1])
        st = self.state_proj(state).view(b, 1, -1)
        h = torch.cat([img, lang, st], dim=1)
        L = h.shape[1]
        # Images and prompt see each other; the state token (last) sees all, nobody sees it.
        mask = torch.ones(L, L, dtype=torch.bool, device=h.device)
        mask[:-1, -1] = False
        pos = torch.arange(L, device=h.device).unsqueeze(0)
        pe = text_model.rotary_emb(h, pos)
        rec = RecordingKV(len(text_model.layers))
        for layer in text_model.layers:
            h = layer(h, attention_mask=mask[None, None], position_embeddings=pe, cache=rec)
        return rec.freeze(next_position=L)

    def velocity(self, x: torch.Tensor, t: torch.Tensor, kv: PrefixKV) -> torch.Tensor:
        return self.expert(x, t, kv)

    def components(self):
        s = self.spec
        vlm = self.vlm
        return {
            "vision": (
                [vlm.vision_model, vlm.connector],
                {
                    "tokens": s.images * s.vision.tokens,
                    "per_image": s.vision.tokens,
                    "patches_per_image": s.vision.patches,
                },
            ),
            "vlm": ([vlm.text_model, self.state_proj], {"tokens": s.prefix_tokens}),
            "expert": ([self.expert], {"tokens": s.chunk, "afm_tokens": 1, "cache_tokens": s.prefix_tokens}),
            "predictor": ([self.predictor], {"tokens": s.predictor.tokens}),
        }
