"""The vector engine's small pages: numpy's huge-page advice is off inside a
run and as it was after it, also when the run fails."""

from __future__ import annotations

import pytest

from vlatime.simulate.vector import pages


def test_small_pages_switch_the_advice_off_and_back():
    switch = pages._advice_switch()
    if switch is None:
        pytest.skip("this numpy has no huge-page switch")
    before = switch(True)
    try:
        with pages.small_pages():
            assert switch(False) is False  # off inside (and left off)
        assert switch(True) is True  # back on after
        with pytest.raises(RuntimeError):
            with pages.small_pages():
                raise RuntimeError("a failing run")
        assert switch(True) is True
    finally:
        switch(before)


def test_the_vector_engine_runs_with_small_pages(monkeypatch, default_profile):
    from vlatime.simulate.run import simulate

    seen = []
    switch = pages._advice_switch()
    if switch is None:
        pytest.skip("this numpy has no huge-page switch")

    def spy(flag):
        seen.append(flag)
        return switch(flag)

    monkeypatch.setattr(pages, "_advice_switch", lambda: spy)
    r = simulate("sync", default_profile, actions=500, engine="vector")
    assert r.engine == "vector" and seen[0] is False and len(seen) == 2
