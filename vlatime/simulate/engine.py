"""The simulated world one pipeline runs in.

It owns the clock (a `simpy.Environment`), the latency streams drawn from the
profile, the event log, the accelerator, the robot and the policy server. A
pipeline is the client's rules: when to observe, what to ask the server for,
and how arriving actions enter the robot's queue. It reaches the world only
through the contract `vlatime.simulate.world.World`, which the runtime's world
implements too, so the same rules drive a real robot.

Design for speed: a simulated action costs at most one SimPy timeout on the
robot (none where the clock can skip it, see `clock`), plus a wait only when
its action is not ready. Generation of a run of actions holds the accelerator
once for all of them and hands the robot their ready times, so the robot
needs no event per generated action.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, Iterator, Optional, Union

import numpy as np
import simpy

from vlatime.profile.distributions import _BLOCK
from vlatime.profile.schema import Profile
from vlatime.simulate import saliency
from vlatime.simulate.accelerator import Accelerator
from vlatime.simulate.clock import SimClock
from vlatime.simulate.payloads import KINDS, UPLINK
from vlatime.simulate.robot import Robot
from vlatime.simulate.server import SimServer
from vlatime.simulate.streams import stage_distributions, stream_seeds
from vlatime.timeline.events import GENERATE, OBSERVE, TRANSPORT, EventLog

if TYPE_CHECKING:  # pragma: no cover
    from vlatime.simulate.network import NetworkRun


class Engine:
    """The simulated world (see the module docstring).

    `draw[stage]()` returns the next latency of that stage in ms. Each stage has
    its own random stream, spawned from `seed` (a number, or a `SeedSequence`),
    so two pipelines run with the same seed see the same sequence of observe
    times, execute times and so on. `rng` is a separate stream for the
    pipeline's own decisions.

    A fleet (`vlatime.fleet`) builds one engine per robot on one clock: it
    passes the shared `env`, and `accelerator`, which makes the robot's port
    onto the fleet's shared accelerator from the engine (its log).
    """

    def __init__(
        self,
        profile: Profile,
        n_actions: int,
        seed: Union[int, np.random.SeedSequence] = 0,
        transport_ms: Optional[float] = None,
        detailed: bool = True,
        execution: str = "measured",
        period_ms: Optional[float] = None,
        env: Optional[SimClock] = None,
        accelerator: Optional[Callable[[Engine], Any]] = None,
        network: Optional[NetworkRun] = None,
    ) -> None:
        self.profile = profile
        self.detailed = detailed
        self.env = SimClock() if env is None else env
        self.log = EventLog()
        decisions, streams = stream_seeds(seed)
        self.rng = np.random.default_rng(decisions)
        st = profile.stages
        self.draw: dict[str, Callable[[], float]] = {}
        for name, dist in stage_distributions(profile, transport_ms, network).items():
            self.draw[name] = dist.stream(np.random.default_rng(streams[name])).__next__
        #: The stage each message kind's leg draws: a reply's `reply_transport` where the profile has one.
        reply = "reply_transport" if "reply_transport" in self.draw else "transport"
        self.leg = {k: "transport" if k in UPLINK else reply for k in KINDS}
        self.network = network
        self.pay = dict(network.pay_ms) if network is not None else dict.fromkeys(KINDS, 0.0)
        self.lossy = network is not None and network.lossy
        if self.lossy:
            self._coin = _uniforms(np.random.default_rng(streams["network_loss"]))
        self.denoise_steps = st.denoise_steps
        if accelerator is None:
            self.accelerator = Accelerator(self.env, self.log, profile.accelerator_concurrent, detailed)
        else:
            self.accelerator = accelerator(self)
        self.robot = Robot(self.env, self.log, None, n_actions, execution, period_ms, draw=self.draw["execute"])
        # A profile that tells cold steps from warm ones (`execute` is then the warm ones').
        self.robot.cold_draw = self.draw.get("execute_cold")
        # A profile whose requests cost the robot's control thread (`send`): a request sent at a
        # step's start runs before that step, as the real client's does.
        self._send = self.draw.get("send")
        self.robot.settle = self._send is not None
        self.server = SimServer(self)
        self.observations = 0

    # -- what pipelines use (`vlatime.simulate.world.World`) ------------------------------

    def new_obs(self) -> int:
        """A fresh observation id."""
        o = self.observations
        self.observations += 1
        return o

    def action_period_ms(self) -> float:
        """How long one action takes, as a client sees it: the control period
        where the robot keeps one, else the mean execute time."""
        return self.robot.period_ms or self.profile.control_period_ms or self.profile.stages.execute.mean()

    def saliency_source(self, spec: str):
        """Where early-observation decisions read saliency: None for a coin
        ('bernoulli'), the parametric model, or a recorded trace (a path)."""
        if spec == "bernoulli":
            return None
        if spec == "parametric":
            return saliency.Parametric(self.rng)
        return saliency.load_trace(spec)

    def capture(self, obs: int) -> float:
        """Capture observation `obs` now, for a request; returns the capture time. It costs
        the robot the profile's `send` where it has one (the capture and the send of the
        request); the server's preprocessing is observe's."""
        if self._send is not None:
            self.robot.hold(self._send())
        return self.env.now

    # -- what the server uses ------------------------------------------------------------

    def attempt(self, kind: str) -> float:
        """One attempt at a message of `kind` (`vlatime.simulate.payloads.KINDS`): the
        transport stage's draw plus, over a network, its payload over the link's bandwidth."""
        return self.draw[self.leg[kind]]() + self.pay[kind]

    def lost(self) -> bool:
        """Whether the attempt just drawn is lost (only on a lossy link)."""
        return next(self._coin) < self.network.link.loss

    def delivery(self, kind: str, at: Optional[float] = None) -> float:
        """A message of `kind` sent at `at` (now by default): its time until it arrives.
        On a lossy link each lost attempt waits for the watchdog's resend
        (`Link.resend_at`), as the live client's requests do."""
        d = self.attempt(kind)
        if not self.lossy:
            return d
        sent = start = self.env.now if at is None else at
        while self.lost():
            sent = self.network.link.resend_at(sent)
            d = self.attempt(kind)
        return sent + d - start

    def send(self, cycle: int, obs: int = -1, kind: str = "observation") -> Optional[simpy.Event]:
        """One message over the transport: the event of its arrival, for the
        sender to yield, or None when it takes no time (then there is nothing
        to schedule: lerobot's client sends on every tick)."""
        d = self.delivery(kind)
        if d <= 0:
            return None
        t = self.env.now
        self.log.add(TRANSPORT, t, t + d, cycle, -1, obs)
        return self.env.timeout(d)

    def observe(self, obs: int, cycle: int):
        """The observe stage on the accelerator (a process step)."""
        return self.accelerator.run(OBSERVE, (self.draw["observe"](),), cycle, obs, kind="observe")

    def generate_chunk(self, obs: int, cycle: int, step: str = "expert_step_chunk", steps: Optional[int] = None):
        """Chunk flow matching: `denoise_steps` Euler steps over the whole chunk."""
        draw = self.draw[step]
        n = self.denoise_steps if steps is None else steps
        return self.accelerator.run(GENERATE, [draw() for _ in range(n)], cycle, obs, kind=step)

    def run(self, until_event: simpy.Event) -> None:
        self.env.process(self.robot.run())
        self.env.run(until=until_event)


def _uniforms(rng: np.random.Generator) -> Iterator[float]:
    """Uniform draws in [0, 1), in blocks as every stage's stream is drawn."""
    while True:
        yield from rng.random(_BLOCK).tolist()
