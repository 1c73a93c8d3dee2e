"""What every pipeline is: a name, a parameter schema, and the client's rules.

A pipeline module defines a `Params` model (named as in the rules table of
docs/concepts/pipelines.md, with the real implementations' defaults and validation
of impossible values) and a `Pipeline` subclass whose `start()` launches the
client's processes on a world and wires the robot's hooks. The world is the
simulator's `Engine` or the runtime's live world: a pipeline uses only the
contract both implement (`vlatime.simulate.world.World`), so one set of rules
drives both. Registration by name makes it reachable from `simulate()` and the CLI.
"""

from __future__ import annotations

import importlib
from typing import ClassVar, Iterator, Mapping, Optional

from pydantic import BaseModel, ConfigDict, Field

from vlatime.profile.schema import Stages
from vlatime.simulate.closed_form import ClosedForm
from vlatime.simulate.pipelines.kernels import VectorSpec

#: The longest chunk, horizon or window a pipeline parameter may name, in
#: actions. Real chunks are tens of actions (pi0.5: 10, ACT: 100); the
#: simulator keeps per-action state for a chunk, so a chunk of 10^9 would
#: exhaust memory before the first action.
MAX_CHUNK = 10_000
#: The most Euler steps per chunk: each is an event on the accelerator lane (real models take about 10).
MAX_DENOISE_STEPS = 1000


class BaseParams(BaseModel):
    """Parameters every pipeline takes."""

    model_config = ConfigDict(extra="forbid", frozen=True, defer_build=True)

    transport: Optional[float] = Field(
        None,
        ge=0,
        allow_inf_nan=False,
        description="one-way transport latency per message in ms (per streamed action for AFM); "
        "unset: the profile's transport distribution",
    )
    control_period_ms: Optional[float] = Field(
        None,
        gt=0,
        allow_inf_nan=False,
        description="the robot's control period for --execute period or paced; unset: the profile's",
    )


class Pipeline:
    """One execution pipeline's client, on one world."""

    name: ClassVar[str]
    summary: ClassVar[str]
    source: ClassVar[str]
    Params: ClassVar[type[BaseParams]] = BaseParams
    rules: ClassVar[str] = ""
    """The scheduling rules, with their sources, as `vlatime pipelines` lists them."""
    protocol: ClassVar[str] = "chunk"
    """The server protocol it speaks (`vlatime.simulate.world.PolicyServer`):
    `chunk`, `stream` or `mailbox` (lerobot's post and get_actions, on two links)."""
    served_chunk: ClassVar[str] = "chunk"
    """The parameter a served model's chunk length sets (`fit_to_chunk`): the
    chunk it generates, or, for a pipeline streaming one action per forward,
    the actions per observation."""
    decides_on_outputs: ClassVar[bool] = False
    """Whether its decisions read what the model outputs (the pending actions,
    the server's saliency predictor): a real run's decisions then become the
    replay's saliency trace, so the simulation decides alike."""

    def __init__(self, world, params: BaseParams) -> None:
        self.world = world
        self.env = world.env
        self.robot = world.robot
        self.server = world.server
        self.params = params

    def start(self) -> None:
        """Start the client's processes and hook the robot."""
        raise NotImplementedError

    @classmethod
    def generation_step(cls, stages: Stages) -> str:
        """The profile stage one denoising step of its generation takes (the
        `step` it passes `PolicyServer.chunk`)."""
        return "expert_step_chunk"

    @classmethod
    def vector(cls, params: BaseParams) -> VectorSpec:
        """The vector engine's recurrence for it with these parameters, or why there is none."""
        return f"{cls.name} has no vector-engine recurrence"

    @classmethod
    def fit_to_chunk(cls, params: dict, chunk: int) -> dict:
        """Its parameters for a served model whose chunk has `chunk` actions:
        `served_chunk` becomes `chunk`, and every horizon that no longer fits is cut to fit."""
        fields = cls.Params.model_fields
        out = dict(params)
        if cls.served_chunk in fields:
            out[cls.served_chunk] = chunk
        for key, limit in (
            ("h", chunk),
            ("s", chunk - int(out.get("d", 1) if out.get("mode") == "paper" else 0)),
            ("overlap", chunk - 1),
            ("N_eo", out.get("h", chunk) - 1),
        ):
            if key in fields:
                default = fields[key].default
                value = out.get(key, default)
                if isinstance(value, int) and value > limit:
                    out[key] = max(limit, 0 if key in ("overlap", "N_eo") else 1)
        return out

    @classmethod
    def closed_form(cls, stages: Stages, params: BaseParams, execution: Execution) -> Optional[ClosedForm]:
        """The steady state from the equations, if they cover this pipeline (means of the stages)."""
        return None

    @classmethod
    def cycle_passes(cls, stages: Stages, params: BaseParams) -> Optional[tuple[float, float]]:
        """A cycle's accelerator work as its two passes, (observe, generation) in
        mean ms, where the rules are a closed loop of that shape: the client
        asks for the next cycle only once this cycle's actions have been
        executed, the server runs the generation pass the instant observe ends,
        and nothing else of its runs on the accelerator. That is the shape the
        fleet's closed form covers (N identical clients of one server,
        `vlatime.fleet.closed_form`); None where the rules are other."""
        return None

    @classmethod
    def notes(cls, stages: Stages, params: BaseParams) -> list[str]:
        """What a user should know about this run that the numbers do not say."""
        return []


class Execution(BaseModel):
    """How actions execute: the mode (`measured`, `period`, `paced`; see
    `vlatime.simulate.robot`) and, for the last two, the control period."""

    model_config = ConfigDict(frozen=True, defer_build=True)

    mode: str = "measured"
    period_ms: Optional[float] = None


def transport_mean(stages: Stages, params: BaseParams) -> float:
    """Mean one-way transport per message: the pipeline's setting, else the profile's."""
    return params.transport if params.transport is not None else stages.transport.mean()


class Registry(Mapping[str, type[Pipeline]]):
    """Pipelines by name, in the order they were declared.

    A declared pipeline's module is imported the first time the pipeline is
    looked up, so a run of one pipeline loads one pipeline module (the CLI's
    start-up); names, `in` and `len` import nothing. Looking up every value
    (`.values()`, `.items()`) imports every module.
    """

    def __init__(self) -> None:
        self._modules: dict[str, str] = {}
        self._classes: dict[str, type[Pipeline]] = {}

    def declare(self, name: str, module: str) -> None:
        """`module` (a dotted path) registers the pipeline `name` when imported."""
        self._modules[name] = module

    def add(self, cls: type[Pipeline]) -> None:
        self._classes[cls.name] = cls

    def __getitem__(self, name: str) -> type[Pipeline]:
        if name not in self._classes and name in self._modules:
            importlib.import_module(self._modules[name])
        return self._classes[name]

    def __iter__(self) -> Iterator[str]:
        return iter(dict.fromkeys([*self._modules, *self._classes]))

    def __len__(self) -> int:
        return len(self._modules.keys() | self._classes.keys())

    def __contains__(self, name: object) -> bool:
        return name in self._modules or name in self._classes


PIPELINES = Registry()


def register(cls: type[Pipeline]) -> type[Pipeline]:
    """Class decorator: make a pipeline reachable by its `name`."""
    PIPELINES.add(cls)
    return cls
