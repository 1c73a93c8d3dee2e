"""The profile format: validation at the boundary, one-line errors, round trips."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vlatime.errors import VlatimeError
from vlatime.profile.distributions import Constant, Empirical, Gamma, LogNormal, Normal, fit
from vlatime.profile.schema import SCHEMA_VERSION, default_profile_path, load_profile


def _write(tmp_path, data, name="p.json"):
    p = tmp_path / name
    p.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return p


def test_default_profile_is_the_derived_paper_profile(default_profile):
    p = default_profile
    assert p.schema_version == SCHEMA_VERSION
    assert p.source.kind == "derived" and "StreamingVLA" in p.source.citation
    st = p.stages
    assert (st.observe.mean(), st.expert_step.mean(), st.denoise_steps, st.execute.mean(), st.predictor.mean()) == (
        58,
        18,
        10,
        27,
        9,
    )


def test_shipped_file_is_the_profiles_folder_copy():
    from conftest import ROOT

    assert default_profile_path().read_bytes() == (ROOT / "profiles" / "paper-a800-pi05.json").read_bytes()


def test_round_trip(tmp_path, default_profile):
    prof = default_profile.model_copy(
        update={
            "stages": default_profile.stages.model_copy(
                update={
                    "observe": Empirical(samples_ms=[50.0, 60.0, 70.0]),
                    "execute": Gamma(shape=4, scale_ms=7),
                    "transport": LogNormal(median_ms=1.0, sigma=0.2),
                    "guided_step": Normal(mean_ms=30, std_ms=3),
                }
            )
        }
    )
    path = prof.save(tmp_path / "x.json")
    assert load_profile(path) == prof
    assert not list(tmp_path.glob(".*tmp"))  # the temporary file was renamed away


@pytest.mark.parametrize(
    "mutate,needle",
    [
        (lambda d: d["stages"]["observe"].update(value_ms=-1), "stages.observe.value_ms"),
        (lambda d: d["stages"].update(execute={"kind": "normal", "mean_ms": 1}), "stages.execute.std_ms"),
        (lambda d: d["stages"].update(execute={"kind": "weibull", "k": 1}), "stages.execute"),
        (lambda d: d["stages"].update(denoise_steps=0), "stages.denoise_steps"),
        (lambda d: d["stages"].pop("observe"), "stages.observe"),
        (lambda d: d["source"].pop("citation"), "source.citation"),
        (lambda d: d.update(bogus=1), "bogus"),
        (lambda d: d["stages"]["expert_step"].update(value_ms=float("inf")), "stages.expert_step.value_ms"),
    ],
)
def test_bad_field_is_named(tmp_path, mutate, needle):
    d = json.loads(default_profile_path().read_text())
    mutate(d)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    with pytest.raises(VlatimeError) as e:
        load_profile(p)
    msg = str(e.value)
    assert "\n" not in msg and str(p) in msg and needle in msg, msg


def test_missing_broken_and_future_profiles(tmp_path):
    with pytest.raises(VlatimeError, match="not found"):
        load_profile(tmp_path / "nope.json")
    with pytest.raises(VlatimeError, match="not valid JSON"):
        load_profile(_write(tmp_path, "{not json"))
    d = json.loads(default_profile_path().read_text())
    d["schema_version"] = 99
    with pytest.raises(VlatimeError, match="schema_version 99"):
        load_profile(_write(tmp_path, d))


def test_deterministic_replaces_distributions_by_means(default_profile):
    prof = default_profile.model_copy(
        update={"stages": default_profile.stages.model_copy(update={"observe": Normal(mean_ms=1.0, std_ms=2.0)})}
    )
    det = prof.deterministic().stages.observe
    assert isinstance(det, Constant)
    # the mean of the normal truncated at 0, not its location parameter
    assert det.value_ms == pytest.approx(
        np.mean(Normal(mean_ms=1.0, std_ms=2.0).sample(np.random.default_rng(0), 400_000)), rel=5e-3
    )


@pytest.mark.parametrize(
    "dist",
    [
        Normal(mean_ms=10, std_ms=3),
        LogNormal(median_ms=10, sigma=0.4),
        Gamma(shape=3, scale_ms=4),
        Empirical(samples_ms=[1, 2, 9]),
    ],
)
def test_sample_means_match(dist):
    x = dist.sample(np.random.default_rng(1), 200_000)
    assert (x >= 0).all()
    assert x.mean() == pytest.approx(dist.mean(), rel=0.01)


def test_fit_picks_the_right_family():
    rng = np.random.default_rng(2)
    assert isinstance(fit(rng.lognormal(np.log(50), 0.6, 400)), LogNormal)
    assert isinstance(fit(np.abs(rng.normal(30, 9, 2000))), Normal)  # symmetric, wide: not lognormal
    assert isinstance(fit([5.0, 5.0, 5.0]), Constant)


def test_a_profile_without_a_cold_step_is_written_as_before(tmp_path):
    # the shipped files hold no execute_cold, and a profile written back holds none either
    from conftest import ROOT

    for path in sorted((ROOT / "profiles").glob("*.json")):
        p = load_profile(path)
        assert "execute_cold" not in json.loads(path.read_text(encoding="utf-8"))["stages"]
        written = json.loads(p.to_json())
        assert "execute_cold" not in written["stages"] and "reply_transport" in written["stages"], path.name
        assert load_profile(p.save(tmp_path / path.name)) == p


def test_a_cold_step_is_an_optional_stage_that_round_trips(tmp_path, default_profile):
    assert default_profile.stages.execute_cold is None
    st = default_profile.stages.model_copy(update={"execute_cold": Gamma(shape=4.0, scale_ms=5.0)})
    p = default_profile.model_copy(update={"stages": st})
    back = load_profile(p.save(tmp_path / "cold.json"))
    assert back.stages.execute_cold == st.execute_cold
    assert back.deterministic().stages.execute_cold == Constant(value_ms=20.0)
