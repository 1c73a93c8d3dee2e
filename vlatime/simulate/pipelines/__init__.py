"""The execution pipelines, one module each, registered by name in `PIPELINES`.

Every module of this package is a pipeline except the shared pieces in
`SHARED`; a pipeline's name is its module's name with `-` for `_`, unless
`NAMES` says otherwise (the names with a `+`, and lerobot's client, whose
module is named for what it models). The modules are found by listing this
folder, so a look-up imports only the pipeline's own module (the CLI's
start-up); the Table-1 pipelines come first, in the paper's order, then any
other in the order of their module names.

Adding a pipeline takes one module here and nothing outside it:

1. `Params`, a `BaseParams` subclass: its parameters, with the real
   implementation's defaults, and validation of impossible values;
2. a `Pipeline` subclass decorated with `@register`, `name` its module's
   name with `-`, with `summary`, `source`, `rules` and `start()`, the
   client's rules on a world (`vlatime.simulate.world.World`, the only
   thing it may reach);
3. what it needs, declared on the class (see `Pipeline`): `protocol` (the
   server protocol), `served_chunk` (what a served model's chunk length
   sets), `decides_on_outputs`, `generation_step(stages)` (the profile stage
   its denoising steps take) and `vector(params)` (its vector-engine
   recurrence, or why it has none); `closed_form`, `cycle_passes` (the
   shape a fleet's closed form covers) and `notes` where it has them;
4. its row in the README's pipeline rules table, and its tests.

`tests/simulate/test_registry.py` checks that what is declared is what registers.
"""

import pkgutil

from vlatime.simulate.pipelines.base import PIPELINES, BaseParams, Pipeline, register

SHARED = ("base", "chunk", "early", "kernels")
"""The modules that are no pipeline: what pipelines share."""

NAMES = {
    "async_inference": "smolvla",
    "afm_neo": "afm+neo",
    "afm_random": "afm+random",
    "afm_anao": "afm+anao",
    "afm_aeo": "afm+aeo",
}
"""Pipeline names that are not their module's name with `-` for `_`."""

TABLE_1 = (
    "sync",
    "rtc",
    "async_inference",
    "vlash",
    "temporal_ensembling",
    "afm",
    "afm_neo",
    "afm_random",
    "afm_anao",
    "afm_aeo",
)
"""The paper's Table 1, in its order: these modules are listed first."""


PATTERN_RUNS = {"chunk": ("sync", {}), "stream": ("afm", {})}
"""The message patterns a profile measured through the serving stack times
(`vlatime.validate.served`), each by a real run of the pipeline that speaks it
plainest: one reply per chunk (openpi's), one streamed frame per action
(StreamingVLA's). A pipeline's pattern is its `protocol`'s (`pattern_of`)."""


def pattern_of(name: str) -> str:
    """The message pattern pipeline `name` speaks: `stream`, or `chunk` for the
    request-and-reply and the mailbox protocols (one reply carries a chunk)."""
    return "stream" if PIPELINES[name].protocol == "stream" else "chunk"


def pipeline_name(module: str) -> str:
    """The name of the pipeline module `module` (its name in this package) defines."""
    return NAMES.get(module, module.replace("_", "-"))


def pipeline_modules() -> list[str]:
    """The pipeline modules of this package, Table 1's first."""
    found = [m.name for m in pkgutil.iter_modules(__path__) if m.name not in SHARED]
    return sorted(found, key=lambda m: (TABLE_1.index(m) if m in TABLE_1 else len(TABLE_1), m))


for _module in pipeline_modules():
    PIPELINES.declare(pipeline_name(_module), f"{__name__}.{_module}")

__all__ = ["PATTERN_RUNS", "PIPELINES", "BaseParams", "Pipeline", "pattern_of", "register"]
