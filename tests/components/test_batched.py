"""Batched passes compute, for each member, what the single-member methods compute for it alone."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("transformers")

from vlatime.components import build  # noqa: E402
from vlatime.components.policies import batched  # noqa: E402
from vlatime.components.policies.flow import rtc_prefix_weights  # noqa: E402

pytestmark = pytest.mark.torch

TS, DTS = [0.0, 1 / 3, 2 / 3], [1 / 3, 1 / 4, 1 / 5]


@pytest.fixture(scope="module", params=["pi05", "smolvla"])
def fleet(request):
    """A tiny policy in fp32, three robots' observations, their batched cache and their own caches."""
    p = build(request.param, "tiny", "cpu", "fp32", seed=0)
    obs = [p.example_observation(seed=i, frame_size=64) for i in range(3)]
    kv = batched.prefix_many(p, batched.embed_many(p, obs), obs)
    return p, obs, kv, [p.observe(o) for o in obs]


def _close(a, b, tol=1e-5):
    return float((a - b).abs().max()) <= tol * max(1.0, float(b.abs().max()))


def test_a_batched_observe_gives_each_member_its_own_cache(fleet):
    p, obs, kv, alone = fleet
    assert kv.keys[0].shape[0] == 3
    rows = batched.split(kv)
    for row, own in zip(rows, alone):
        assert row.next_position == own.next_position
        assert all(_close(a, b) for a, b in zip(row.keys + row.values, own.keys + own.values))


def test_a_batch_of_one_is_the_single_pass_to_the_bit(fleet):
    p, obs, _, alone = fleet
    one = batched.prefix_many(p, batched.embed_many(p, obs[:1]), obs[:1])
    assert all(torch.equal(a, b) for a, b in zip(one.keys, alone[0].keys))
    x = p.initial_noise(3)
    for t, dt in zip(TS, DTS):
        assert torch.equal(batched.chunk_step_many(p, x, [t], [dt], one), p.chunk_step(x, t, alone[0], dt))
        prev, w = torch.randn_like(x), rtc_prefix_weights(p.spec.chunk, 1, 2)
        got = batched.guided_step_many(p, x, [t], [dt], one, prev, w.view(1, -1))
        assert torch.equal(got, p.guided_step(x, t, alone[0], prev, w, dt))
        s = torch.randn(1, 1, p.spec.action_dim)
        a, nxt = batched.afm_step_many(p, s, [t], [dt], one)
        a1, n1 = p.afm_step(s, t, alone[0], dt)
        assert torch.equal(a, a1) and torch.equal(nxt, n1)


def test_batched_expert_steps_match_each_member_at_its_own_time_and_step(fleet):
    p, _, kv, alone = fleet
    stacked = batched.stack(batched.split(kv))
    x = torch.cat([p.initial_noise(i) for i in range(3)])
    out = batched.chunk_step_many(p, x, TS, DTS, stacked)
    prev, w = torch.randn_like(x), torch.rand(3, p.spec.chunk)
    guided = batched.guided_step_many(p, x, TS, DTS, stacked, prev, w)
    s = torch.randn(3, 1, p.spec.action_dim)
    a, _ = batched.afm_step_many(p, s, TS, DTS, stacked)
    for i in range(3):
        sl = slice(i, i + 1)
        assert _close(out[sl], p.chunk_step(x[sl], TS[i], alone[i], DTS[i]))
        assert _close(guided[sl], p.guided_step(x[sl], TS[i], alone[i], prev[sl], w[i], DTS[i]))
        assert _close(a[sl], p.afm_step(s[sl], TS[i], alone[i], DTS[i])[0])


def test_the_predictor_head_batches_with_one_norm_per_member(fleet):
    p, obs, _, _ = fleet
    emb = batched.embed_many(p, obs)[:: p.spec.images]
    pending = torch.randn(3, p.spec.predictor.action_dim)
    delta, norm = batched.predictor_many(p, emb, pending)
    assert norm.shape == (3,)
    for i in range(3):
        d1, n1 = p.saliency_from(emb[i : i + 1], pending[i])
        assert _close(delta[i : i + 1], d1) and _close(norm[i : i + 1], n1)


def test_caches_of_different_prefix_lengths_refuse_to_stack(fleet):
    _, _, kv, alone = fleet
    other = batched.member(kv, 1)
    other.next_position += 1
    with pytest.raises(ValueError, match="different prefix lengths"):
        batched.stack([alone[0], other])
    assert batched.stack([alone[0]]) is alone[0]
