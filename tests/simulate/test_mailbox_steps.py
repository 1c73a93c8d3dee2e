"""A mailbox answer that reaches the client during an action's execution is taken when the
execution ends, as the live client's one thread takes it (`SimServer.get_actions`,
`Robot.when_stepped`). The timeline is worked out by hand from the rules in
`vlatime.simulate.pipelines.async_inference`, not by running the simulator."""

from __future__ import annotations

import pytest
import simpy

from conftest import constant_profile
from vlatime.profile.distributions import Constant
from vlatime.simulate.robot import Action, Robot
from vlatime.simulate.run import simulate
from vlatime.timeline.events import EventLog
from vlatime.timeline.metrics import executions


def test_an_answer_during_a_step_is_taken_after_it_and_no_timestep_runs_twice():
    # chunk 4, g 0.5, execute 1, tick 10, every leg 0.1, inference 0.75 (observe 0.25 + 5 x 0.1).
    prof = constant_profile(
        observe=0.25, step=0.1, execute=1.0, transport=0.1, denoise_steps=5, reply_transport=Constant(value_ms=0.1)
    ).model_copy(update={"control_period_ms": 10.0})
    r = simulate("smolvla", prof, actions=6, params={"chunk": 4, "inference_latency": 0.0}, keep_log=True)
    ex = executions(r.log, r.capture, r.fresh)
    # Chunk 0 (obs 0, steps 0-3) lands at 0.95, in the idle tick: steps 0, 1 at 10, 11. After
    # step 1 (queue 2 <= g * 4) obs 1 (timestep 1) goes, is answered at 12.95, during step 2
    # (12.2-13.2): taken at 13.2, after obs 2 went. Its steps 1, 2 are done by then: 3 (blended
    # with chunk 0's: 0.3 x 0 + 0.7 x 12) and 4 survive. Obs 2 (timestep 2, captured at 13.2) is
    # answered at 14.15, during step 3, taken at 14.4: step 4 blends 0.3 x 12 + 0.7 x 13.2.
    # Each step after the first two waits 0.2 for its post's two legs.
    assert ex.start.tolist() == pytest.approx([10, 11, 12.2, 13.4, 14.6, 15.8])
    assert ex.obs.tolist() == [0, 0, 0, 1, 2, 3]
    assert ex.capture.tolist()[3:5] == pytest.approx([0.7 * 12, 0.3 * 12 + 0.7 * 13.2])
    assert ex.fresh.tolist()[3:5] == pytest.approx([12, 13.2])


def _robot(mode: str) -> tuple[simpy.Environment, Robot]:
    env = simpy.Environment()
    robot = Robot(env, EventLog(), None, 1, mode, period_ms=5.0, draw=lambda: 1.0)
    robot.after_step = lambda a, i: None  # a hook: the general loop, as a mailbox pipeline's
    robot.push(Action(0, 0.5, 0.0))
    return env, robot


@pytest.mark.parametrize("mode", ["measured", "paced"])
def test_when_stepped_fires_as_the_execution_ends_not_the_period(mode):
    env, robot = _robot(mode)
    seen = {}

    def asker():
        seen["idle"] = robot.when_stepped()
        yield env.timeout(1.0)
        ev = robot.when_stepped()
        yield ev
        seen["at"], seen["executed"] = env.now, robot.executed

    env.process(asker())
    env.process(robot.run())
    env.run()
    assert seen["idle"] is None  # no execution under way at 0
    # Executed 0.5-1.5; paced, the action's span lasts the period (to 5.5), the execution does not.
    assert seen["at"] == pytest.approx(1.5)
    assert seen["executed"] == (1 if mode == "measured" else 0)
    assert robot.when_stepped() is None


def test_the_hookless_measured_loop_answers_when_stepped_too():
    env = simpy.Environment()
    robot = Robot(env, EventLog(), None, 2, "measured", draw=lambda: 1.0)
    robot.extend([Action(0, 0.0, 0.0), Action(0, 0.0, 0.0)])
    seen = []

    def asker():
        yield env.timeout(1.5)
        yield robot.when_stepped()
        seen.append(env.now)

    env.process(asker())
    env.process(robot.run())
    env.run()
    assert seen == pytest.approx([2.0])
