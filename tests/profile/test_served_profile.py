"""`vlatime profile --server URL --env lift`: a served profile, the robot on this machine."""

from __future__ import annotations

import pytest

from serverproc import start_server, stop_server

pytestmark = [pytest.mark.torch, pytest.mark.robosuite]


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    s = start_server(tmp_path_factory.mktemp("served-profile"))
    yield s
    stop_server(s.proc)


@pytest.mark.parametrize("pattern", ["chunk", "stream"])
def test_a_served_profile_times_its_pattern_through_the_server(served, tmp_path, pattern, capsys):
    from vlatime.commands.profile import profile_main
    from vlatime.profile.schema import load_profile

    out = tmp_path / f"{pattern}.json"
    profile_main(server=served.url, samples=2, warmup=1, out=str(out), env="lift", pattern=pattern)
    p = load_profile(out)
    assert p.name.endswith(f"(served, {pattern})")
    st = p.stages
    # Measured by the robot's real run: the model's actions in env.step, both legs apart.
    # an action after the robot idled (the halts for a chunk) is its own stage where the run had enough
    cold = st.execute_cold.samples_ms if st.execute_cold is not None else []
    assert st.execute.kind == "empirical" and len(st.execute.samples_ms) + len(cold) >= 50
    assert st.transport.kind == "empirical" and st.reply_transport.kind == "empirical"
    step = st.expert_step if pattern == "stream" else st.expert_step_chunk
    assert step.kind == "empirical" and step.mean() > 0
    assert "Served profile" in p.source.notes


def test_a_served_profile_names_its_pattern_or_refuses(served, tmp_path):
    from vlatime.commands.profile import profile_main
    from vlatime.errors import VlatimeError

    with pytest.raises(VlatimeError, match="--pattern"):
        profile_main(server=served.url, out=str(tmp_path / "x.json"), env="lift", pattern="burst")
