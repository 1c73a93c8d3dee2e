"""`smolvla`: lerobot asynchronous inference, as SmolVLA runs it.

The client's control loop ticks once per control period, also with an empty
queue. Each tick: pop and perform one action if one is queued (its timestep
becomes `latest_action`); then, if `queue_size / chunk_size <= g`
(`chunk_size_threshold`, code default 0.5; always before the first chunk),
capture an observation stamped `max(latest_action, 0)` and send it, a
blocking call; then sleep out the period. There is no in-flight gate.

The server keeps only the newest observation (a queue of one), skips one whose
timestep was already predicted unless it is `must_go` (sent with an empty
queue, once per received chunk), and its receiver asks again as soon as it has
an answer, so inference runs back to back. It answers no sooner than
`inference_latency` (1/30 s) after the question arrived. Action i of a chunk is
stamped `i_0 + i` from the observation's timestep; on arrival the client drops
every action with `timestep <= latest_action` (so chunk[0] of every chunk but
the first), blends overlapping timesteps with `aggregate` (`weighted_average`:
0.3 old + 0.7 new), and the survivors replace the queue.
[lerobot src/lerobot/async_inference/robot_client.py, policy_server.py]

A chunk that reaches the client while an action executes is taken when that
execution ends, after the loop's step (its timestep is then `latest_action`),
as vlatime's live client, one thread, takes it (`SimServer.get_actions`).

A blended action's staleness is the blend of its sources' ages, weighted as
the blend; its freshest-source age is that of the newest chunk.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from vlatime.simulate.pipelines.base import Pipeline, register
from vlatime.simulate.pipelines.chunk import ChunkParams, denoise_steps
from vlatime.simulate.robot import Action
from vlatime.simulate.server import Mailbox, Mailed

#: weight of the old action in each of lerobot's aggregate functions
OLD_WEIGHT = {"weighted_average": 0.3, "latest_only": 0.0, "average": 0.5, "conservative": 0.7}


class SmolVLAParams(ChunkParams):
    g: float = Field(
        0.5, ge=0, le=1, allow_inf_nan=False, description="chunk_size_threshold: send when queue/chunk <= g"
    )
    aggregate: Literal["weighted_average", "latest_only", "average", "conservative"] = Field(
        "weighted_average", description="how overlapping timesteps are blended"
    )
    inference_latency: float = Field(
        1000.0 / 30, ge=0, allow_inf_nan=False, description="ms the server's answer takes at least (lerobot: 1/fps)"
    )

    @model_validator(mode="after")
    def _chunk_outlives_its_first_action(self):
        # lerobot drops every chunk's first action (its timestep is the one just performed).
        if self.chunk < 2:
            raise ValueError(f"chunk={self.chunk}: lerobot drops each chunk's first action, so a chunk of 1 never runs")
        return self


@register
class SmolVLAAsync(Pipeline):
    name = "smolvla"
    summary = "lerobot async inference: observe every tick while the queue is at most g * chunk"
    source = "lerobot async_inference robot_client.py, policy_server.py"
    rules = (
        "tick every period: perform one action, then observe (blocking send) while queue/chunk <= g; "
        "server: queue of one, skip predicted timesteps unless must_go, answer >= inference_latency; "
        "arrival: drop timesteps <= latest, blend the overlap, replace the queue"
    )
    Params = SmolVLAParams
    protocol = "mailbox"

    @classmethod
    def vector(cls, params) -> str:
        return f"{cls.name} is event-driven (its client ticks and its server keeps a mailbox)"

    def start(self) -> None:
        world = self.world
        self._steps = denoise_steps(world.profile.stages, self.params)
        self._w_old = OLD_WEIGHT[self.params.aggregate]
        self._box = Mailbox()
        self._latest = -1
        self._chunk_size = -1  # lerobot's action_chunk_size: the longest chunk received
        self._must_go = True
        robot = self.robot
        robot.blends = True
        robot.tick = world.action_period_ms()
        robot.after_step = self._after_step
        robot.on_idle = self._maybe_observe
        self.env.process(self._receiver())

    def _after_step(self, action: Action, index: int):
        self._latest = action.step
        return self._maybe_observe()

    def _maybe_observe(self):
        """The tick's observation, if the queue is low enough: a blocking send, or None."""
        q = len(self.robot.queue)
        # Before the first chunk lerobot computes 0 / -1 = -0.0 <= g: always ready.
        if self._chunk_size > 0 and q / self._chunk_size > self.params.g:
            return None
        world = self.world
        obs = world.new_obs()
        must_go = self._must_go and q == 0
        if must_go:
            self._must_go = False
        m = Mailed(obs, world.capture(obs), max(self._latest, 0), must_go)
        return self.server.post(self._box, m, obs)

    def _receiver(self):
        while True:
            m, reply = yield from self.server.get_actions(self._box, self._steps, self.params.inference_latency)
            self._chunk_size = max(self._chunk_size, self.params.chunk)
            self.robot.replace(self._merge(m, reply))
            self._must_go = True

    def _merge(self, m: Mailed, reply) -> list[Action]:
        """lerobot's _aggregate_action_queues: the chunk's actions after
        `latest_action`, blended with the queued ones of the same timestep."""
        old = {a.step: a for a in self.robot.queue}
        w = self._w_old
        out = []
        for i in range(self.params.chunk):
            step = m.timestep + i
            if step <= self._latest:
                continue
            values = None if reply.actions is None else reply.actions[i]
            prev = old.get(step)
            capture = m.capture
            if prev is not None:
                capture = w * prev.capture + (1 - w) * m.capture
                if values is not None and prev.values is not None:
                    values = w * prev.values + (1 - w) * values
            out.append(Action(m.obs, reply.at, capture, step, fresh=m.capture, values=values))
        return out
