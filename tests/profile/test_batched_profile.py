"""`vlatime profile --batch`: each model stage timed at each batch size, into the profile's batch curves."""

from __future__ import annotations

import pytest

from conftest import assert_one_line_error
from vlatime.errors import VlatimeError
from vlatime.profile.batch import BATCH_STAGES
from vlatime.profile.batched import RAW_KEY, parse_batch, parse_sizes
from vlatime.profile.measure import request


@pytest.mark.parametrize(
    "text,sizes", [("1,2,4,8", (1, 2, 4, 8)), ("8,1,2", (1, 2, 8)), ("1..4", (1, 2, 3, 4)), ([2, 1], (1, 2))]
)
def test_batch_sizes_read_as_whatif_reads_them(text, sizes):
    assert parse_batch(text) == sizes
    assert parse_batch(None) == ()
    from vlatime.whatif.batch import parse_sizes as whatif_sizes

    assert whatif_sizes is parse_sizes  # one reading of --batch for both commands


@pytest.mark.parametrize("text", ["0", "1,1", "4..1", "1..100000", "1,99999", "a", "", "2.5", "-2"])
def test_bad_batch_sizes_are_refused_before_any_build(text):
    with pytest.raises(VlatimeError, match="batch"):
        request("pi05", "tiny", device="cpu", batch=text)


@pytest.mark.parametrize(
    "args,words",
    [
        (["--model", "pi05", "--batch", "0"], ["batch size"]),
        (["--model", "pi05", "--batch", "1,x"], ["--batch expects whole numbers"]),
        (["--model", "pi05", "--describe", "--batch", "2"], ["--describe", "--batch"]),
        (["--server", "ws://127.0.0.1:9", "--batch", "2"], ["--server", "--batch"]),
    ],
)
def test_cli_batch_mistakes_are_one_line(run_cli, args, words):
    assert_one_line_error(run_cli("profile", *args), *words)


@pytest.fixture(scope="module")
def batched_profile(tmp_path_factory):
    pytest.importorskip("torch")
    pytest.importorskip("transformers")
    from vlatime.profile.measure import run

    out = tmp_path_factory.mktemp("batch") / "p.json"
    req = request("pi05", "tiny", device="cpu", samples=3, warmup=1, threads=1, out=out, batch="1,2,3")
    return run(req, progress=False)


@pytest.mark.torch
def test_every_model_stage_has_a_curve_at_every_size(batched_profile):
    prof, _ = batched_profile
    curves = prof.stages.batch
    assert set(curves) == set(BATCH_STAGES)
    for stage, points in curves.items():
        assert sorted(points) == [1, 2, 3]
        for b in points:
            key = RAW_KEY.format(stage=stage, batch=b)
            assert len(prof.raw_samples[key]) == 3 and len(prof.warmup_samples[key]) == 1
            assert all(x > 0 for x in prof.raw_samples[key])
    assert "Batch curves" in prof.source.notes


@pytest.mark.torch
def test_the_curves_round_trip_and_the_simulator_reads_them(batched_profile):
    from vlatime.profile.schema import load_profile

    prof, path = batched_profile
    loaded = load_profile(path)
    assert loaded == prof
    d = loaded.batch_cost("observe", 2)
    assert d == loaded.stages.batch["observe"][2]
    mid = loaded.batch_cost("expert_step_chunk", 2)
    assert mid.mean() > 0
    with pytest.raises(VlatimeError, match="up to 3"):
        loaded.batch_cost("observe", 4)
