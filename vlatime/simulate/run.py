"""`simulate()`: run one pipeline on one profile and measure it.

This is the library call behind `vlatime simulate`. It validates the pipeline
name and parameters (the boundary), builds an `Engine`, lets the pipeline start
its processes, runs until the requested number of actions has executed, and
measures the event log.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping, Optional, Union

import numpy as np
from pydantic import ValidationError

from vlatime.errors import VlatimeError, first_error
from vlatime.profile.schema import Profile, load_profile
from vlatime.simulate.closed_form import ClosedForm, robot_stages_note
from vlatime.simulate.comparison import rows_with_overrides
from vlatime.simulate.network import NetworkLike, for_run, load_network, network_note
from vlatime.simulate.pipelines import PIPELINES
from vlatime.simulate.pipelines.base import Execution
from vlatime.simulate.robot import EXECUTION_MODES
from vlatime.timeline.events import EventLog
from vlatime.timeline.metrics import Metrics, compute

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

DEFAULT_ACTIONS = 10_000

#: The longest run the SimPy engine accepts: what it keeps per executed action
#: (benchmarks/results/design_notes.json, `simpy_engine_memory_and_rate`) and
#: how fast it runs (benchmarks/results/sim_throughput.json) make this a few GB
#: and a minute or two; beyond it a run would exhaust memory before it
#: finished. The vector engine keeps less and accepts more (`vector.MAX_ACTIONS`).
#: Longer studies are better run as several seeds.
MAX_ACTIONS = 20_000_000
ENGINES = ("auto", "simpy", "vector")
"""`auto`: the vector engine where it covers the run exactly and no log is kept, else SimPy."""
ProfileLike = Union[Profile, str, "os.PathLike[str]", None]


def run_label(pipeline: str, params: Mapping[str, Any]) -> str:
    """A pipeline's name with the parameters that differ from its defaults: 'sync (h=10)'."""
    defaults = PIPELINES[pipeline].Params().model_dump()
    diff = [f"{k}={v}" for k, v in params.items() if defaults.get(k) != v]
    return f"{pipeline} ({', '.join(diff)})" if diff else pipeline


def slug(text: str) -> str:
    """A file-name-safe form of a run label or profile name: 'sync (h=10)' -> 'sync-h-10'."""
    s = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")
    return s or "x"


@dataclass
class SimResult:
    """One simulated run: its metrics, the closed form beside them, and (if kept) its spans."""

    pipeline: str
    params: dict
    profile: str
    seed: int
    deterministic: bool
    metrics: Metrics
    closed_form: Optional[ClosedForm]
    execution: dict = field(default_factory=lambda: {"mode": "measured", "period_ms": None})
    notes: list = field(default_factory=list)
    engine: str = "simpy"
    """The engine that ran it: `simpy` or `vector` (both give the same numbers)."""
    network: Optional[str] = None
    """The network link it crossed (`vlatime.simulate.network`), by id; None: the profile's transport alone."""
    log: Optional[EventLog] = field(default=None, repr=False)
    capture: Optional[np.ndarray] = field(default=None, repr=False)
    fresh: Optional[np.ndarray] = field(default=None, repr=False)
    name: Optional[str] = None
    """A label of its own (e.g. 'sync, measured' for a real run shown beside its simulation)."""

    @property
    def label(self) -> str:
        """The pipeline name, with the parameters that differ from its defaults."""
        return self.name or run_label(self.pipeline, self.params)

    def to_dict(self) -> dict:
        """The JSON object `vlatime simulate --format json` prints."""
        m = self.metrics
        out = {
            "pipeline": self.pipeline,
            "params": self.params,
            "T_action_ms": m.T_action_ms,
            "T_halt_ms": m.T_halt_ms,
            "O_ge_ms": m.O_ge_ms,
            "O_oe_ms": m.O_oe_ms,
            "halts_per_100_actions": m.halts_per_100_actions,
            "idle_gap_ms": m.idle_gap_ms,
            "staleness_ms": m.staleness_ms,
            "staleness_actions": m.staleness_actions,
            "freshest_staleness_ms": m.freshest_staleness_ms,
            "accelerator_utilisation": m.accelerator_utilisation,
            "actions": m.actions,
            "cycles": m.cycles,
            "closed_form": None
            if self.closed_form is None
            else {
                "T_action_ms": self.closed_form.T_action_ms,
                "T_halt_ms": self.closed_form.T_halt_ms,
                "O_ge_ms": self.closed_form.O_ge_ms,
                "O_oe_ms": self.closed_form.O_oe_ms,
            },
            "profile": self.profile,
            "seed": self.seed,
            "deterministic": self.deterministic,
            "execute": self.execution,
            "notes": self.notes,
            "engine": self.engine,
            "wall_ms": m.wall_ms,
            "startup_ms": m.startup_ms,
        }
        if self.network is not None:
            out["network"] = self.network
        return out

    def summary_row(self) -> dict:
        """The headline numbers as one flat table row (comparisons, sweeps)."""
        m, c = self.metrics, self.closed_form
        return {
            "pipeline": self.pipeline,
            "T_action_ms": m.T_action_ms,
            "T_halt_ms": m.T_halt_ms,
            "closed_T_action_ms": c.T_action_ms if c else None,
            "closed_T_halt_ms": c.T_halt_ms if c else None,
            "O_ge_ms": m.O_ge_ms,
            "O_oe_ms": m.O_oe_ms,
            "halts_per_100_actions": m.halts_per_100_actions,
            "staleness_ms_mean": m.staleness_ms["mean"],
            "staleness_actions_mean": m.staleness_actions["mean"],
            "accelerator_utilisation": m.accelerator_utilisation,
        }

    def spans(self) -> pd.DataFrame:
        """The event log as a table (needs `keep_log=True`)."""
        if self.log is None:
            raise VlatimeError("this run kept no event log: simulate with keep_log=True")
        return self.log.to_dataframe()


def resolve_profile(profile: ProfileLike) -> Profile:
    if isinstance(profile, Profile):
        return profile
    return load_profile(profile)


def pipeline_class(name: str):
    try:
        return PIPELINES[name]
    except KeyError:
        raise VlatimeError(f"unknown pipeline {name!r}; valid: {', '.join(PIPELINES)}") from None


def resolve_params(name: str, overrides: Optional[Mapping[str, Any]] = None):
    """Validate parameter overrides for a pipeline; errors name the parameter."""
    cls = pipeline_class(name)
    overrides = dict(overrides or {})
    fields = cls.Params.model_fields
    for k in overrides:
        if k not in fields:
            raise VlatimeError(f"unknown parameter {k!r} for pipeline {name!r}; valid: {', '.join(fields)}")
    try:
        return cls.Params(**overrides)
    except ValidationError as e:
        key, msg = first_error(e)
        if key:
            key = key.split(".")[0]
            raise VlatimeError(f"invalid parameter {key}={overrides.get(key)!r} for {name!r}: {msg}") from None
        raise VlatimeError(f"invalid parameters for {name!r}: {msg}") from None


def check_actions(actions: Any, what: str = "actions", limit: int = MAX_ACTIONS, engine: str = "") -> int:
    """`actions` as a run length: a whole number from 1 to `limit` (the
    engine's: `MAX_ACTIONS` for SimPy)."""
    if isinstance(actions, bool) or not isinstance(actions, (int, np.integer)) or actions < 1:
        raise VlatimeError(f"{what} must be a whole number >= 1, got {actions!r}")
    if actions > limit:
        by = f" on the {engine} engine" if engine else ""
        raise VlatimeError(
            f"{what}={actions} is more than a run can hold in memory{by} (at most {limit:,}); run several seeds instead"
        )
    return int(actions)


def vector_runs(pipeline: str, params: Optional[Mapping[str, Any]] = None) -> bool:
    """Whether the vector engine covers this pipeline with these parameters."""
    from vlatime.simulate import vector

    return vector.not_covered(pipeline, resolve_params(pipeline, params)) is None


def choose_engine(engine: str, pipeline: str, params, keep_log: bool, actions: Any, network=None, profile=None) -> str:
    """The engine that runs: `simpy` or `vector` (see `ENGINES`); the run
    length is checked against that engine's limit. A lossy `network` (a
    `Link`) is SimPy's alone: the vector engine has no resends."""
    if engine not in ENGINES:
        raise VlatimeError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if engine == "simpy":
        check_actions(actions, limit=MAX_ACTIONS, engine="simpy")
        return engine
    from vlatime.simulate import vector

    why = vector.not_covered(pipeline, params)
    if why is None and network is not None and network.loss > 0:
        why = f"a lossy link ({network.id}, loss {network.loss:g}): the vector engine has no resends"
    if why is None and profile is not None and profile.stages.reply_transport is not None:
        why = "a profile with a reply_transport stage (a served one): the vector engine draws one transport"
    extra = profile.stages.robot_stages() if profile is not None else []
    if why is None and extra:
        why = f"a profile with {' and '.join(extra)} (a served one): the vector engine's robot only executes"
    if engine == "vector" and why is not None:
        raise VlatimeError(f"the vector engine does not run this: {why}; use --engine simpy or auto")
    if engine == "vector" or (why is None and not keep_log):
        check_actions(actions, limit=vector.MAX_ACTIONS, engine="vector")
        return "vector"
    check_actions(actions, limit=MAX_ACTIONS, engine="simpy")
    return "simpy"


def resolve_execution(execute: str, profile: Profile, params) -> Execution:
    """The execution mode, with the control period the robot keeps (the
    pipeline's `control_period_ms`, else the profile's) where the mode needs one."""
    if execute not in EXECUTION_MODES:
        raise VlatimeError(f"execute must be one of {', '.join(EXECUTION_MODES)}, got {execute!r}")
    if execute == "measured":
        return Execution()
    period = params.control_period_ms or profile.control_period_ms
    if period is None:
        raise VlatimeError(
            f"--execute {execute} needs a control period: profile {profile.name!r} records no "
            "control_period_ms; give one with --set control_period_ms=MS"
        )
    return Execution(mode=execute, period_ms=period)


def check_seed(seed: Any) -> int:
    """A random seed: a whole number >= 0 (numpy's SeedSequence takes no negatives)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise VlatimeError(f"seed must be a whole number >= 0, got {seed!r}")
    return int(seed)


def simulate(
    pipeline: str,
    profile: ProfileLike = None,
    actions: int = DEFAULT_ACTIONS,
    seed: int = 0,
    params: Optional[Mapping[str, Any]] = None,
    deterministic: bool = False,
    keep_log: bool = False,
    execute: str = "measured",
    engine: str = "auto",
    network: NetworkLike = None,
) -> SimResult:
    """Simulate `actions` executed actions of `pipeline` on `profile`.

    `profile` is a `Profile`, a path, or None for the shipped default.
    `params` overrides the pipeline's parameters (see `vlatime pipelines`).
    `deterministic` replaces every latency distribution by its mean, which is
    where the closed form must hold exactly. `keep_log` keeps the full event log
    on the result (`.spans()`, traces, charts); otherwise it is dropped once the
    metrics are measured. `execute` is how actions take time (see
    `vlatime.simulate.robot`): `measured` (the profile's execute time, back to
    back), `period` (a real robot on the grid of its control period) or
    `paced` (openpi's Runtime: each step lasts at least one period).
    `engine` is `auto`, `simpy` or `vector` (see `ENGINES`); the result says
    which ran. `network` puts a link between robot and server (a preset name,
    a trace or link file, a `Link`; see `vlatime.simulate.network`); it adds
    to the profile's transport stage, and a run over one has no closed form.
    """
    cls = pipeline_class(pipeline)
    p = resolve_params(pipeline, params)
    link = load_network(network)
    if isinstance(actions, bool) or not isinstance(actions, (int, np.integer)) or actions < 1:
        check_actions(actions)
    prof = resolve_profile(profile)
    used = choose_engine(engine, pipeline, p, keep_log, actions, link, prof)
    actions = int(actions)
    seed = check_seed(seed)
    execution = resolve_execution(execute, prof, p)
    run_prof = prof.deterministic() if deterministic else prof
    net = for_run(link, p, prof, deterministic)
    apart = robot_stages_note(prof.stages)  # the closed forms know a robot that only executes
    closed = cls.closed_form(run_prof.stages, p, execution) if net is None and apart is None else None
    notes = cls.notes(run_prof.stages, p) + ([] if net is None else [network_note(net.link)])
    notes += [apart] if apart else []
    out = None
    if used == "vector":
        from vlatime.simulate.vector import simulate_vector

        out = simulate_vector(pipeline, p, run_prof, actions, seed, execution, keep_log, network=net)
        if out is None:
            used = "simpy"
            notes = notes + ["the vector engine met simultaneous events whose order SimPy decides: SimPy ran this"]
    if out is not None:
        metrics, log, capture, fresh = out.metrics, out.log, out.capture, out.fresh
    else:
        metrics, log, capture, fresh = _simpy_run(cls, p, run_prof, actions, seed, execution, keep_log, net)
    return SimResult(
        pipeline=pipeline,
        params=p.model_dump(),
        profile=prof.name,
        seed=seed,
        deterministic=deterministic,
        metrics=metrics,
        closed_form=closed,
        execution=execution.model_dump(),
        notes=notes,
        log=log,
        capture=capture,
        fresh=fresh,
        engine=used,
        network=None if link is None else link.id,
    )


def _simpy_run(cls, p, run_prof: Profile, actions: int, seed: int, execution: Execution, keep_log: bool, net=None):
    """The SimPy engine's run: (metrics, log, capture, fresh), the last three
    only with `keep_log`."""
    from vlatime.simulate.engine import Engine  # not on the vector engine's path

    eng = Engine(
        run_prof,
        int(actions),
        seed=seed,
        transport_ms=p.transport,
        detailed=keep_log,
        execution=execution.mode,
        period_ms=execution.period_ms,
        network=net,
    )
    pipe = cls(eng, p)
    pipe.start()
    eng.run(eng.robot.done)
    capture = np.frombuffer(eng.robot.capture, dtype=np.float64)
    fresh = np.frombuffer(eng.robot.fresh, dtype=np.float64) if eng.robot.blends else None
    metrics = compute(eng.log, capture, eng.accelerator.busy_ms(), fresh)
    if not keep_log:
        return metrics, None, None, None
    capture = capture.copy()
    return metrics, eng.log, capture, capture if fresh is None else fresh.copy()


def simulate_all(
    profile: ProfileLike = None,
    actions: int = DEFAULT_ACTIONS,
    seed: int = 0,
    params: Optional[Mapping[str, Any]] = None,
    deterministic: bool = False,
    keep_log: bool = False,
    execute: str = "measured",
    engine: str = "auto",
    network: NetworkLike = None,
) -> list[SimResult]:
    """Every pipeline side by side on one profile (`vlatime.simulate.comparison.COMPARISON`).

    A parameter override applies to every pipeline that has that parameter; a
    key no pipeline has is an error. With `engine="vector"` the pipelines it
    does not cover run on SimPy (each result says which engine ran it), as
    every pipeline does over a lossy `network`.
    """
    params = dict(params or {})
    for k in params:
        if not any(k in c.Params.model_fields for c in PIPELINES.values()):
            raise VlatimeError(f"unknown parameter {k!r}: no pipeline has it")
    prof = resolve_profile(profile)
    link = load_network(network)
    vector_ok = link is None or link.loss == 0
    out = []
    for name, mine in rows_with_overrides(params):
        out.append(
            simulate(
                name,
                prof,
                actions,
                seed,
                mine,
                deterministic,
                keep_log,
                execute,
                engine if engine != "vector" or (vector_ok and vector_runs(name, mine)) else "simpy",
                link,
            )
        )
    return out
