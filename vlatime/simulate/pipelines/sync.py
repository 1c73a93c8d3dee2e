"""`sync`: synchronous action chunking, the pi0.5 LIBERO client.

Observe only when the action plan is empty; generate a chunk of `chunk`
actions with `denoise_steps` Euler steps; execute the first `h` (replan steps:
5 in openpi's example, 10 without replanning); repeat. The openpi-client
`ActionChunkBroker` does the same: a new call only when its `action_horizon`
actions are used up. [openpi examples/libero/main.py; packages/openpi-client
action_chunk_broker.py]
"""

from __future__ import annotations

from typing import Optional

from pydantic import Field, model_validator

from vlatime.profile.schema import Stages
from vlatime.simulate import closed_form as cf
from vlatime.simulate.pipelines.base import MAX_CHUNK, Execution, Pipeline, register, transport_mean
from vlatime.simulate.pipelines.chunk import ChunkParams, chunk_actions, denoise_steps
from vlatime.simulate.pipelines.kernels import ChunkRecurrence


class SyncParams(ChunkParams):
    h: int = Field(5, ge=1, le=MAX_CHUNK, description="actions executed per observation (openpi replan_steps)")

    @model_validator(mode="after")
    def _h_within_chunk(self):
        if self.h > self.chunk:
            raise ValueError(f"h={self.h} must be <= chunk={self.chunk}")
        return self


@register
class Sync(Pipeline):
    name = "sync"
    summary = "synchronous chunking: observe, generate a chunk, execute h actions, repeat"
    source = "openpi examples/libero/main.py; openpi-client ActionChunkBroker"
    rules = "observe when the plan is empty (blocking); execute the first h of the chunk back to back"
    Params = SyncParams

    @classmethod
    def vector(cls, params) -> ChunkRecurrence:
        return ChunkRecurrence(params.h)

    def start(self) -> None:
        self.env.process(self._client())

    def _client(self):
        world, robot = self.world, self.robot
        h, steps = self.params.h, denoise_steps(world.profile.stages, self.params)
        k = 0
        while True:
            if k > 0:
                yield robot.when_finished(k * h - 1)
            obs = world.new_obs()
            capture = world.capture(obs)
            reply = yield from self.server.chunk(obs, k, steps)
            robot.extend(chunk_actions(reply, capture, 0, h))
            k += 1

    @classmethod
    def cycle_passes(cls, stages: Stages, params) -> Optional[tuple[float, float]]:
        return stages.observe.mean(), denoise_steps(stages, params) * stages.chunk_step().mean()

    @classmethod
    def closed_form(cls, stages: Stages, params, execution: Execution) -> Optional[cf.ClosedForm]:
        return cf.sync(
            stages.observe.mean(),
            stages.chunk_step().mean(),
            denoise_steps(stages, params),
            stages.execute.mean(),
            params.h,
            transport_mean(stages, params),
            execution.mode,
            execution.period_ms,
        )
