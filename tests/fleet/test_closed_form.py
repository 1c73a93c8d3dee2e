"""The fifo closed form of N identical robots against the simulation, to 1e-9, in every regime it claims;
and the reasons it gives where it claims none.

Profiles are built from constants so that each regime of
`vlatime.fleet.closed_form` holds for the N under test: for sync,
W = observe + 10 steps and Z = 2 transport + h execute; for afm (h = 10,
execute no longer than a step), W = observe + 10 steps and Z = 2 transport
+ execute.
"""

from __future__ import annotations

import pytest

from conftest import constant_profile
from vlatime.fleet.closed_form import fleet_closed_form
from vlatime.fleet.run import plan_fleet, simulate_fleet
from vlatime.fleet.schedulers import parse_batching
from vlatime.fleet.spec import parse_groups

FIELDS = ("T_action_ms", "T_halt_ms", "O_ge_ms", "O_oe_ms")


def _run(pipeline, profile, n, stagger, execute="measured", params=None, policy="fifo", actions=400):
    plans = plan_fleet(parse_groups(pipeline), n, profile, 20.0, execute, stagger, params or {}, 0)
    return simulate_fleet(plans, profile, parse_batching(policy), actions, 0, True, "measured", stagger)


def _assert_matches(run, regime: str):
    cf = run.closed_form
    assert cf is not None, run.notes
    assert cf.regime.startswith(regime), cf.regime
    for r in run.robots:
        for f in FIELDS:
            sim, want = getattr(r.metrics, f), getattr(cf, f)
            assert sim == pytest.approx(want, rel=1e-9, abs=1e-9), (r.plan.index, f, sim, want)


def _sync(n):
    """sync, h=5: W = 10 + 10 x 9 = 100, Z = 5 e with e = 20 (n - 1) - 9: (n-1) W + o < C1 <= n W."""
    return constant_profile(observe=10.0, step=9.0, execute=20.0 * (n - 1) - 9.0)


@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_sync_round_robin(n):
    run = _run("sync", _sync(n), n, stagger=100.0)
    _assert_matches(run, "round robin")
    assert run.closed_form.period_ms == pytest.approx(n * 100.0)


@pytest.mark.parametrize("n,stagger", [(3, 80.0), (4, 90.0), (6, 99.0)])
def test_sync_round_robin_from_packed_starts(n, stagger):
    _assert_matches(_run("sync", _sync(n), n, stagger=stagger), "round robin")


@pytest.mark.parametrize("n,transport", [(2, 0.0), (3, 3.0)])
def test_sync_round_robin_with_transport(n, transport):
    # Z = 2 t + 5 e stays inside the window: take e so that it does
    e = (100.0 * (n - 1) - 45.0 - 2 * transport) / 5
    prof = constant_profile(observe=10.0, step=9.0, execute=e, transport=transport)
    _assert_matches(_run("sync", prof, n, stagger=100.0), "round robin")


@pytest.mark.parametrize("n", [2, 4, 6])
def test_sync_never_contended(n):
    prof = constant_profile(observe=10.0, step=9.0, execute=100.0)  # C1 = 600, W = 100
    _assert_matches(_run("sync", prof, n, stagger=600.0 / n), "never contended")


@pytest.mark.parametrize("execute", ["period", "paced"])
def test_sync_never_contended_on_a_control_grid(execute):
    prof = constant_profile(observe=10.0, step=9.0, execute=30.0)
    run = _run("sync", prof, 3, stagger=110.0, execute=execute)  # C1 = 350 (period: 100 + 5 x 50)
    _assert_matches(run, "never contended")


@pytest.mark.parametrize("n,stagger", [(3, 80.0), (4, 90.0), (5, 95.0)])
def test_sync_spaced_by_the_server(n, stagger):
    prof = constant_profile(observe=10.0, step=9.0, execute=100.0)  # C1 = 600 >= n W
    _assert_matches(_run("sync", prof, n, stagger=stagger), "spaced by the server")


def _afm(n):
    """afm, h = 10: W = 5 + 10 x 20 = 205, Z = 2 t + 15 inside ((n-2) W + o, (n-1) W]."""
    t = ((n - 1.5) * 205.0 + 5.0 - 15.0) / 2
    return constant_profile(observe=5.0, step=20.0, execute=15.0, transport=t)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_afm_round_robin(n):
    run = _run("afm", _afm(n), n, stagger=205.0)
    _assert_matches(run, "round robin")
    assert run.closed_form.T_action_ms == pytest.approx(n * 205.0 / 10)


@pytest.mark.parametrize("n", [2, 3])
def test_afm_never_contended(n):
    prof = constant_profile(observe=5.0, step=20.0, execute=15.0, transport=400.0)  # C1 = 1020
    _assert_matches(_run("afm", prof, n, stagger=1020.0 / n), "never contended")


def test_an_early_observation_variant_without_early_observation_is_afm():
    _assert_matches(_run("afm+aeo", _afm(2), 2, stagger=205.0, params={"N_eo": 0}), "round robin")


def test_one_robot_is_the_one_robot_closed_form():
    run = _run("sync", constant_profile(observe=58.0, step=18.0, execute=27.0), 1, stagger=0.0)
    _assert_matches(run, "one robot")


def _why(pipeline="sync", n=3, stagger=100.0, policy="fifo", profile=None, params=None, mixed=None):
    prof = profile or _sync(n)
    plans = plan_fleet(parse_groups(mixed or pipeline), n, prof, 20.0, "measured", stagger, params or {}, 0)
    cf, why = fleet_closed_form(plans, prof.deterministic().stages, policy, stagger, prof.accelerator_concurrent)
    assert cf is None
    return why


def test_no_closed_form_for_batching():
    assert "fifo's" in _why(policy="continuous")


def test_no_closed_form_for_random_starts():
    assert "random" in _why(stagger=None)


def test_no_closed_form_for_a_mixed_fleet():
    assert "not identical" in _why(mixed="sync,afm")


def test_no_closed_form_for_early_observation():
    assert "closed loop" in _why("afm+neo")


def test_no_closed_form_for_overlapping_stages():
    prof = _sync(3).model_copy(update={"accelerator_concurrent": True})
    assert "overlap" in _why(profile=prof)


def test_no_closed_form_past_one_generation_of_saturation():
    assert "overtake" in _why(profile=constant_profile(observe=10.0, step=9.0, execute=10.0), n=4)


def test_no_closed_form_for_starts_that_collide():
    assert "collide" in _why(stagger=0.0)


def test_where_none_applies_the_simulation_says_why():
    run = _run("sync", _sync(3), 3, stagger=0.0)
    assert run.closed_form is None and any("no closed form" in n for n in run.notes)


def test_only_closed_loop_pipelines_declare_their_two_passes(default_profile):
    from vlatime.simulate.pipelines import PIPELINES

    declared = {name for name, cls in PIPELINES.items() if cls.cycle_passes(default_profile.stages, cls.Params())}
    assert declared == {"sync", "afm"}  # the early-observation variants observe while a cycle executes
