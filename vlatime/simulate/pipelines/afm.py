"""`afm`: StreamingVLA action flow matching, no early observation.

After the observe stage the action expert produces one action per forward
(`expert_step`); each action streams to the robot as soon as it exists and
executes as soon as it has arrived and the previous one has finished. `h`
actions per observation (10: no replanning). The next observation starts
when the cycle's last action has finished executing. The server handles one
message at a time. [paper Sec. 4.1, Algorithm 2; gen-robot/StreamingVLA
svla_pytorch.py, streaming_websocket_policy_server.py, examples/libero/streamingvla.py]

The early-observation variants (`afm+neo`, `afm+random`, `afm+anao`,
`afm+aeo`) subclass this one. When `N_eo` actions of the cycle remain, they
may send the next observation early (`_early`): the client decides (neo,
random, anao), or the server's saliency predictor does (aeo), after which the
client reads the verdict once its last action is done.
"""

from __future__ import annotations

from typing import Optional

from pydantic import Field

from vlatime.profile.schema import Stages
from vlatime.simulate import closed_form as cf
from vlatime.simulate.pipelines.base import MAX_CHUNK, BaseParams, Execution, Pipeline, register, transport_mean
from vlatime.simulate.pipelines.kernels import AFMRecurrence
from vlatime.simulate.server import StreamRequest


class AFMParams(BaseParams):
    h: int = Field(10, ge=1, le=MAX_CHUNK, description="actions generated and executed per observation")


@register
class AFM(Pipeline):
    name = "afm"
    summary = "action flow matching: one expert forward per action, streamed; observe after the last action"
    source = "StreamingVLA Sec. 4.1, Algorithm 2; gen-robot/StreamingVLA svla_pytorch.py"
    rules = "observe after the cycle's last action; the expert streams h actions, one per forward"
    Params = AFMParams
    protocol = "stream"
    served_chunk = "h"

    @classmethod
    def generation_step(cls, stages: Stages) -> str:
        return "expert_step"

    @classmethod
    def vector(cls, params) -> AFMRecurrence:
        return AFMRecurrence("none")

    def _send(self, cycle: int, first: int, judge=None) -> StreamRequest:
        """Capture an observation now and send it; the server streams its actions
        from global index `first` on. `judge` gates it on the server (aeo)."""
        world = self.world
        obs = world.new_obs()
        eta = self._eta if judge is not None else None
        req = StreamRequest(obs, cycle, world.capture(obs), self._h, first, judge, self._on_path, eta)
        return self.server.stream(req)

    def _early(self, cycle: int, first: int) -> Optional[StreamRequest]:
        """The early observation of the cycle after the one starting at `first`:
        the sent request, or None when there is none. Called the instant the
        robot finishes that cycle's action h - N_eo - 1."""
        return None

    def start(self) -> None:
        # Read once: a pydantic attribute a model lacks costs an exception per lookup.
        p = self.params
        self._h, self.n_eo = p.h, getattr(p, "N_eo", 0)
        self._on_path = getattr(p, "predictor_on_critical_path", True)
        self._eta = getattr(p, "eta", None)
        self._send(0, 0)
        self._plan(0)

    def _plan(self, k: int) -> None:
        """Cycle k's decision points: they run the instant the robot finishes an
        action, before it takes the next, when the client looks at its queue."""
        h, n = self._h, self.n_eo
        first = k * h
        if n == 0:
            self.robot.call_at_finish(first + h - 1, lambda: self._cycle_end(k, None))
            return

        def early_point():
            early = self._early(k + 1, first)
            self.robot.call_at_finish(first + h - 1, lambda: self._cycle_end(k, early))

        self.robot.call_at_finish(first + h - n - 1, early_point)

    def _cycle_end(self, k: int, early: Optional[StreamRequest]) -> None:
        first = (k + 1) * self._h
        if early is None:
            self._send(k + 1, first)
        elif early.judge is not None:
            self.env.process(self._verdict(k + 1, first, early))
        self._plan(k + 1)

    def _verdict(self, cycle: int, first: int, early: StreamRequest):
        """The server's verdict on an early observation, read after the cycle's
        last action: a decline means a normal observation now."""
        went = yield early.decided
        if not went:
            self._send(cycle, first)

    @classmethod
    def cycle_passes(cls, stages: Stages, params: BaseParams) -> Optional[tuple[float, float]]:
        if getattr(params, "N_eo", 0):
            return None  # the next observation runs while this cycle executes
        return stages.observe.mean(), params.h * stages.expert_step.mean()

    @classmethod
    def closed_form(cls, stages: Stages, params: BaseParams, execution: Execution) -> Optional[cf.ClosedForm]:
        if execution.mode != "measured":
            return None
        return cf.afm(
            stages.observe.mean(),
            stages.expert_step.mean(),
            stages.execute.mean(),
            params.h,
            0,
            transport_mean(stages, params),
        )
