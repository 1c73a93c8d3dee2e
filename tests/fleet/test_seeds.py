"""A fleet's streams: robot 0 is the single run's, the others and the batches have streams of their own."""

from __future__ import annotations

import numpy as np

from vlatime.fleet.seeds import batch_rng, robot_seed, stagger_rng
from vlatime.simulate.streams import stream_seeds


def _first(seed):
    _, streams = stream_seeds(seed)
    return np.random.default_rng(streams["observe"]).random()


def test_robot_zero_draws_what_a_single_run_draws():
    assert robot_seed(7, 0) == 7


def test_every_robot_draws_differently():
    firsts = {_first(robot_seed(7, i)) for i in range(8)}
    assert len(firsts) == 8


def test_a_robots_streams_depend_on_its_index_alone():
    assert _first(robot_seed(7, 3)) == _first(robot_seed(7, 3))
    assert _first(robot_seed(7, 3)) != _first(robot_seed(8, 3))


def test_a_seed_sequence_gives_the_same_streams_every_time():
    ss = robot_seed(7, 2)
    assert _first(ss) == _first(ss)  # spawning does not wear the sequence out


def test_batch_and_stagger_streams_are_apart_from_the_robots():
    a, b = batch_rng(7, 0, 2).random(), stagger_rng(7).random()
    assert len({a, b, _first(7), _first(robot_seed(7, 1))}) == 4
    assert batch_rng(7, 0, 2).random() == a and batch_rng(7, 0, 3).random() != a
