"""The runtime's world: what a pipeline reaches, on the wall clock, with a
real robot simulator and a real policy server.

It implements the contract the simulator's `Engine` does
(`vlatime.simulate.world.World`), so the pipeline modules run here
unchanged: the same rules, the same robot loop, the same execution modes.
What differs is underneath: the clock is `LiveEnvironment`, an action is a
robosuite `env.step` of the model's action, the server is `LiveServer`
speaking the wire protocol, and early-observation decisions read the real
actions (anao) or the server's real predictor (aeo).
"""

from __future__ import annotations

import time
import uuid
from typing import Optional

import numpy as np

from vlatime.runtime.client.livelog import LiveLog
from vlatime.runtime.client.remote import LiveServer
from vlatime.simulate.robot import Action, Robot

#: Outputs of random-weight models are clipped to this before env.step: the
#: timing is what matters, not the task, and the arm must stay in range.
POSE_LIMIT = 0.3


def safe_action(values: Optional[np.ndarray], dim: int) -> np.ndarray:
    """The model's action as a safe OSC_POSE command: pose deltas clipped, gripper open or closed."""
    a = np.zeros(dim)
    if values is not None:
        v = np.asarray(values, dtype=float).reshape(-1)[:dim]
        a[: v.size] = np.nan_to_num(v)
    a[:-1] = np.clip(a[:-1], -POSE_LIMIT, POSE_LIMIT)
    a[-1] = 1.0 if a[-1] >= 0 else -1.0
    return a


class LiveSaliency:
    """anao's saliency from the real pending actions: the L2 norm of their sum."""

    def __init__(self, world: LiveWorld) -> None:
        self.world = world

    def sample(self, step: int) -> tuple[float, float]:
        norm = float(np.linalg.norm(self.world.pending_sum()))
        self.world.log.write({"kind": "decide", "step": step, "action_norm": norm, "embedding_change": None})
        return norm, float("nan")


class LiveWorld:
    """See the module docstring. `lift` is a `LiftExecution` (robosuite Lift)."""

    def __init__(
        self,
        profile,
        lift,
        uri: str,
        n_actions: int,
        log: LiveLog,
        execution: str = "measured",
        period_ms: Optional[float] = None,
        seed: int = 0,
        frames: Optional[list] = None,
        prompt: str = "pick up the red cube and lift it",
        faults=None,
    ) -> None:
        self.profile = profile
        self.lift = lift
        self.env = log.env
        self.log = log
        self.detailed = True
        self.robot = Robot(self.env, log, self._execute, n_actions, execution, period_ms)
        self.robot.settle = True
        self.server = LiveServer(self, uri)
        self.rng = np.random.default_rng(seed)
        self.session = uuid.uuid4().hex
        self.observations = 0
        self.frames = frames if frames is not None else _frames(seed)
        self.prompt = prompt
        self.faults = faults
        self._payloads: dict[int, dict] = {}
        self._capture_ns: dict[int, int] = {}
        self._mailed: dict[int, object] = {}

    # -- what pipelines use (`vlatime.simulate.world.World`) ------------------------------

    def new_obs(self) -> int:
        o = self.observations
        self.observations += 1
        return o

    def capture(self, obs: int) -> float:
        """Read the robot's state now and keep the observation to send (camera
        frames are fixed images: see `vlatime validate`'s notes)."""
        t0 = time.monotonic_ns()
        state = np.zeros(8, np.float32)
        s = self.lift.state()
        state[: min(8, s.size)] = s[:8]
        self._payloads[obs] = {
            "observation/image": self.frames[0],
            "observation/wrist_image": self.frames[1],
            "observation/state": state,
            "prompt": self.prompt,
        }
        t1 = time.monotonic_ns()
        self._capture_ns[obs] = t0
        self.log.span("client", "capture", t0, t1, obs=obs)
        return self.env.ms(t0)

    def saliency_source(self, spec: str):
        return LiveSaliency(self)

    def action_period_ms(self) -> float:
        return self.robot.period_ms or self.profile.control_period_ms or self.profile.stages.execute.mean()

    # -- what the server proxy uses ------------------------------------------------------

    def payload(self, obs: int) -> dict:
        return self._payloads.get(obs) or self._payloads[max(self._payloads)]

    def capture_ns(self, obs: int) -> int:
        return self._capture_ns.get(obs, time.monotonic_ns())

    def pending_sum(self) -> np.ndarray:
        """The sum of the actions received and not yet executed (what StreamingVLA's client sends)."""
        vs = [a.values for a in self.robot.queue if a.values is not None and a.ready <= self.env.now]
        dim = self.lift.action_dim
        return np.sum(np.stack(vs), axis=0)[:dim].astype(np.float32) if vs else np.zeros(dim, np.float32)

    def remember(self, m) -> None:
        self._mailed[m.obs] = m

    def recall(self, obs: int):
        return self._mailed[obs]

    def fault(self, what: str) -> None:
        self.log.write({"kind": "fault", "t_ns": time.monotonic_ns(), "what": what})

    def log_send(self, obs: int, payload: dict, done_ns: Optional[int] = None) -> None:
        self.log.sent(obs, payload, done_ns)

    def log_reply(self, obs: int, frame: dict, t_ns: int, delivered_ns: int | None = None) -> None:
        self.log.reply(obs, frame, t_ns, delivered_ns)

    def log_decision(self, req, saliency: Optional[float], went: bool) -> None:
        self.log.decision(req, saliency, went, self.pending_sum())

    # -- the robot's action ---------------------------------------------------------------

    def _execute(self, action: Action) -> float:
        t0 = time.perf_counter()
        if self.faults is not None:
            self.faults.before_step(self, self.robot.started - 1)
        command = safe_action(action.values, self.lift.action_dim)
        self.lift.step(command)
        ms = (time.perf_counter() - t0) * 1e3
        self.log.step(self.robot.started - 1, ms, command)
        return ms


def _frames(seed: int, size: int = 224) -> list[np.ndarray]:
    """Two fixed camera frames (uint8, size x size x 3), as a LIBERO client sends."""
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 256, (size, size, 3), dtype=np.uint8) for _ in range(2)]
