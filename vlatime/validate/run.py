"""`validate()`: real runs of every pipeline, against what the simulator says.

It (1) measures a profile on this machine under the runtime's pinning,
unless one is given; (2) starts the policy server (`vlatime serve`'s library
call, `python -m vlatime.runtime.server`) pinned to the server's cores and
waits for its `/healthz`; (3) runs the robot client for each pipeline in a
process of its own, pinned to the client's cores; (4) compares each real run
with its replay and with the prediction (`vlatime.validate.fidelity`).
`vlatime validate` (`vlatime.commands.validate`) picks the runs and writes the
report folder.

Each pipeline's run and result are written as soon as it finishes (atomic
files under `runs/<pipeline>/`), so a validate killed with -9 keeps the
finished pipelines' results, and a rerun with the same folder skips them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

from vlatime.checks import one_of, regular_file
from vlatime.dtypes import CHOICES as DTYPES
from vlatime.errors import VlatimeError
from vlatime.profile.schema import load_profile
from vlatime.runtime import logs
from vlatime.runtime.client import faults as faults_mod
from vlatime.runtime.convert import LiveRun, replay_profile, to_run
from vlatime.simulate.run import SimResult, check_actions, run_label, simulate, slug
from vlatime.timeline.metrics import executions
from vlatime.validate import inputs, served, supervise
from vlatime.validate.fidelity import DRIFT, MODEL_STAGES, Fidelity, at_run_speed, compare, stage_drift
from vlatime.validate.realrun import real_run
from vlatime.validate.supervise import ServerProcess, free_port, serve_command, stop_on_sigterm

#: What a validation's predictions come from (`validate`'s `profile_kind`).
PROFILE_KINDS = ("served", "in-process")
#: Whether the load on the machine rose during a run enough to distrust it:
#: the 1-minute load average grew by more than this many runnable tasks.
LOAD_RISE = 0.75


@dataclass
class PipelineCheck:
    """One pipeline's real run beside its replay and its prediction."""

    label: str
    pipeline: str
    params: dict
    measured: SimResult
    replay: SimResult
    predicted: list[SimResult]
    fidelity: Fidelity
    log: str
    load_before: float
    load_after: float
    faults: list[str] = field(default_factory=list)
    #: `fidelity.stage_drift`: the run's model stages against the profile's.
    drift: dict[str, float] = field(default_factory=dict)
    #: The name of the profile the prediction came from.
    predicted_from: str = ""

    @property
    def load_rose(self) -> bool:
        return self.load_after - self.load_before > LOAD_RISE

    @property
    def drifted(self) -> bool:
        """Whether a model stage ran more than `fidelity.DRIFT` off the profile's speed."""
        return any(abs(d) > DRIFT for k, d in self.drift.items() if k in MODEL_STAGES)


@dataclass
class Validation:
    out: Path
    profile: str
    model: str
    preset: str
    execute: str
    actions: int
    checks: list[PipelineCheck]
    failures: dict[str, str]
    files: list[str] = field(default_factory=list)
    server_restarts: int = 0


def _as_result(run: LiveRun, name: str, params: dict, label: str) -> SimResult:
    return SimResult(
        pipeline=name,
        params=params,
        profile="real run",
        seed=0,
        deterministic=False,
        metrics=run.metrics(),
        closed_form=None,
        log=run.events,
        capture=run.capture,
        fresh=run.fresh,
        name=f"{label}, measured",
    )


def with_saliency(name: str, params: dict, run: LiveRun, folder: Path) -> dict:
    """For the pipelines that decide on what the model outputs (anao, aeo:
    `Pipeline.decides_on_outputs`), the run's own decisions as a saliency trace,
    so the simulation decides alike; the run writes it as `saliency.csv`."""
    from vlatime.simulate.pipelines import PIPELINES

    if not PIPELINES[name].decides_on_outputs:
        return params
    from vlatime.runtime.convert import saliency_trace
    from vlatime.simulate.run import resolve_params
    from vlatime.simulate.saliency import write_trace

    an, ec = saliency_trace(run, resolve_params(name, params).N_eo)
    path = write_trace(folder / "saliency.csv", an, ec)
    return {**params, "saliency": str(path)}


def fit_to_model(name: str, params: dict, chunk: int) -> dict:
    """A pipeline's parameters for a model whose chunk has `chunk` actions: the
    chunking pipelines generate that chunk, AFM streams that many actions per
    observation, and every horizon that no longer fits is cut to fit
    (`Pipeline.fit_to_chunk`)."""
    from vlatime.simulate.pipelines import PIPELINES

    return PIPELINES[name].fit_to_chunk(params, chunk)


def check_pipeline(
    label: str, name: str, params: dict, log: Path, profile, execute: str, seeds: int, load: tuple[float, float]
) -> PipelineCheck:
    """Measure a finished run's log and set its replay and prediction beside it."""
    run = to_run(logs.read(log))
    measured = _as_result(run, name, params, label)
    n = run.actions
    params = with_saliency(name, params, run, log.parent)
    replay = simulate(name, replay_profile(run, profile), n, 0, params, keep_log=True, execute=execute)
    replay.name = f"{label}, replay"
    predicted = [simulate(name, profile, n, s, params, keep_log=s == 0, execute=execute) for s in range(seeds)]
    predicted[0].name = f"{label}, predicted"
    drift = stage_drift(run.durations, profile.stages, run.idle_before, run.sends_in_actions)
    timed = at_run_speed(profile, drift)
    retimed = [simulate(name, timed, n, s, params, execute=execute).metrics for s in range(seeds)]
    ex = [executions(r.log, r.capture, r.fresh) for r in (measured, replay, predicted[0])]
    fid = compare(label, measured.metrics, replay.metrics, [p.metrics for p in predicted], *ex, retimed=retimed)
    return PipelineCheck(
        label,
        name,
        params,
        measured,
        replay,
        predicted,
        fid,
        str(log),
        load[0],
        load[1],
        [f["what"] for f in run.faults],
        drift,
        profile.name,
    )


def _one(
    label: str, name: str, params: dict, server: ServerProcess, prof_path: Path, out: Path, args: dict, profile
) -> tuple[Optional[PipelineCheck], Optional[str]]:
    """One pipeline: its real run (unless one with the same spec finished there), then its checks
    against `profile`, the prediction's."""
    run, why = real_run(out / "runs" / slug(label), name, params, server.uri, prof_path, args)
    if run is None:
        return None, why
    check = check_pipeline(
        label, name, params, run.log, profile, args["execute"], args["seeds"], (run.load_before, run.load_after)
    )
    return check, None


def validate(
    runs: Sequence[tuple[str, dict]],
    model: str = "pi05",
    preset: str = "small",
    actions: int = 300,
    execute: str = "measured",
    profile: Optional[str] = None,
    out: Optional[str] = None,
    faults: Sequence[str] = (),
    seeds: int = 20,
    server_cores: Sequence[int] = (1,),
    client_cores: Sequence[int] = (0,),
    seed: int = 0,
    progress=None,
    reply_timeout_ms: float = 10_000.0,
    dtype: str = "auto",
    profile_kind: str = "served",
) -> Validation:
    """Validate `runs` ((pipeline, params) pairs, as `select_pipelines` gives them) on `model` at `preset`;
    see the module doc. `profile_kind` says what the predictions come from: `served`, a profile
    of each message pattern measured through the serving stack (`vlatime.validate.served`),
    `profile` (or the one measured here) its base; `in-process`, `profile` itself."""
    from vlatime.components import MODELS, PRESET_NAMES

    if model not in MODELS or preset not in PRESET_NAMES:
        raise VlatimeError(
            f"unknown model/preset {model}/{preset}; valid: {', '.join(MODELS)} / {', '.join(PRESET_NAMES)}"
        )
    one_of("dtype", dtype, DTYPES)
    one_of("profile kind", profile_kind, PROFILE_KINDS)
    actions = check_actions(actions)
    faults_mod.parse(faults)  # a bad fault is an error before minutes of work
    seeds = inputs.check_seeds(seeds)
    server_cores, client_cores = (
        inputs.check_cores("--server-cores", server_cores),
        inputs.check_cores("--client-cores", client_cores),
    )
    inputs.check_installed()
    out_path = Path(out) if out is not None else Path("reports") / "validation" / f"{model}-{preset}"
    with stop_on_sigterm():
        inputs.claim(out_path)
        prof_path = regular_file(profile) if profile else out_path / "profile.json"
        if not prof_path.is_file():
            if profile:
                raise VlatimeError(f"{profile}: profile not found")
            # With dtype auto the profile records which dtype it chose, and why.
            supervise.measure_profile(model, preset, prof_path, server_cores, dtype=dtype)
        prof = load_profile(prof_path)
        args = dict(
            actions=actions,
            execute=execute,
            faults=faults,
            client_cores=client_cores,
            seeds=seeds,
            seed=seed,
            timeout_s=run_timeout(prof, actions),
            reply_timeout_ms=reply_timeout_ms,
            model=model,
            preset=preset,
            server_cores=server_cores,
            profile_kind=profile_kind,
        )
        return _validate(runs, out_path, prof_path, prof, args, inputs.serving_dtype(prof, dtype), progress)


def _validate(runs, out_path: Path, prof_path: Path, prof, args: dict, dtype: str, progress) -> Validation:
    """The real runs, their checks and the report, once the arguments (`args`, every run's
    settings) are checked and the profile is there."""
    port, server_log = free_port(), out_path / "runs" / "server.jsonl"
    server = ServerProcess(
        serve_command(
            args["model"], args["preset"], port, cores=args["server_cores"], dtype=dtype, log=str(server_log)
        ),
        "127.0.0.1",
        port,
        out_path / "runs" / "server.stderr",
    )
    checks, failures = [], {}
    try:
        server.start()  # inside: a SIGTERM while it starts up stops it too
        chunk = model_chunk(server)
        fitted = []  # a small model's chunk can make two rows one configuration
        for name, params in runs:
            if (name, fit_to_model(name, params, chunk)) not in fitted:
                fitted.append((name, fit_to_model(name, params, chunk)))
        predict_from = prediction_profiles(fitted, server, prof_path, prof, out_path, args, chunk, progress)
        for name, params in fitted:
            label = run_label(name, params)
            if progress:
                progress(label)
            from vlatime.simulate.pipelines import pattern_of

            check, why = _one(label, name, params, server, prof_path, out_path, args, predict_from[pattern_of(name)])
            if check is not None:
                checks.append(check)
            else:
                failures[label] = why
    finally:
        server.stop()
    if server_log.exists():
        logs.compress(server_log)
    return Validation(
        out_path,
        prof.name,
        args["model"],
        args["preset"],
        args["execute"],
        args["actions"],
        checks,
        failures,
        server_restarts=server.restarts,
    )


def prediction_profiles(fitted, server, prof_path: Path, prof, out_path: Path, args: dict, chunk: int, progress):
    """The profile each message pattern's pipelines are predicted from: `prof` itself
    (in-process), or one measured through the server for each pattern (served)."""
    from vlatime.simulate.pipelines import PATTERN_RUNS

    wanted = served.patterns(name for name, _ in fitted)
    if args["profile_kind"] == "in-process":
        return dict.fromkeys(PATTERN_RUNS, prof)
    runs = {p: (PATTERN_RUNS[p][0], fit_to_model(*PATTERN_RUNS[p], chunk)) for p in wanted}
    paths = served.measure(prof_path, server.uri, out_path, runs, args, progress)
    return {p: load_profile(path) for p, path in paths.items()}


def model_chunk(server: ServerProcess) -> int:
    """The served model's chunk, from its metadata frame."""
    from vlatime.transport.wire_client import WireClient

    client = WireClient(server.uri)
    try:
        return int(client.metadata["chunk"])
    finally:
        client.close()


def run_timeout(profile, actions: int) -> float:
    """A bound on one real run: the slowest pipeline's predicted time, many times over."""
    st = profile.stages
    per_action = st.observe.mean() + st.denoise_steps * st.chunk_step().mean() + st.execute.mean()
    return 300.0 + 20.0 * actions * per_action / 1000.0
