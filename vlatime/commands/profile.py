"""`vlatime profile`: validate the arguments, describe or measure, write the profile, print it.

The measuring is the library's (`vlatime.profile.measure`, `vlatime.profile.live`);
the printing is `vlatime.report.text`'s.
"""

from __future__ import annotations

from typing import Optional

from vlatime.checks import one_of
from vlatime.errors import VlatimeError
from vlatime.profile.live import live_request, measure_live
from vlatime.profile.measure import FORMATS, counts, request, run, summary
from vlatime.report.text import describe_table, profile_summary


def profile_main(
    model: Optional[str] = None,
    preset: str = "full",
    device: str = "auto",
    dtype: str = "auto",
    samples: int | str = 10,
    warmup: int | str = 2,
    threads: int | str | None = None,
    stages: Optional[str] = None,
    env: str = "none",
    out: Optional[str] = None,
    describe: bool = False,
    fmt: str = "table",
    server: Optional[str] = None,
    cameras: str = "render",
    pattern: str = "chunk",
    batch: Optional[str] = None,
) -> None:
    """Everything `vlatime profile` does: validate, then describe or measure and write, and print;
    with `server` (a ws:// URL), profile that running policy server instead (`profile.live`)."""
    one_of("format", fmt, FORMATS)
    if server is not None:
        if model is not None or describe or batch is not None:
            raise VlatimeError("--server profiles a running server: give it without --model, --describe and --batch")
        return live_main(server, samples, warmup, out, fmt, env, pattern)
    if model is None:
        raise VlatimeError("--model is required (or --server ws://HOST:PORT to profile a running policy server)")
    if describe:
        if batch is not None:
            raise VlatimeError("--describe builds nothing, so it times no batch: give it without --batch")
        print(describe_table(counts(model, preset), fmt), end="")
        return
    profile, path = run(
        request(model, preset, device, dtype, samples, warmup, threads, stages, env, out, cameras=cameras, batch=batch)
    )
    print(profile_summary(profile, summary(profile), path, fmt), end="")


def live_main(
    server: str,
    samples: int | str = 10,
    warmup: int | str = 2,
    out=None,
    fmt: str = "table",
    env: str = "none",
    pattern: str = "chunk",
) -> None:
    """Everything `vlatime profile --server` does: check, time, write atomically, print.

    With `env="lift"` (a vlatime server only) the profile is served: after the spans'
    profile, a real robot client on this machine runs `pattern` (one reply per chunk, or
    one streamed frame per action) against the server, stepping robosuite Lift with the
    model's actions, and every stage it measured replaces the spans' one
    (`vlatime.validate.served`): the stages as a deployment's robot meets them."""
    one_of("--env", env, ("none", "lift"))
    one_of("--pattern", pattern, ("chunk", "stream"))
    req = live_request(server, samples, warmup, out)
    profile = measure_live(req)
    if env == "lift":
        profile = _served(req, profile, pattern)
    path = profile.save(req.output_path)
    print(profile_summary(profile, summary(profile), path, fmt), end="")


def _served(req, spans_profile, pattern: str):
    """The served profile of `pattern` on the server at `req.url`, on top of `spans_profile`."""
    import tempfile
    from pathlib import Path

    from vlatime.checks import require
    from vlatime.profile.schema import load_profile
    from vlatime.simulate.pipelines import PATTERN_RUNS
    from vlatime.validate import served
    from vlatime.validate.run import fit_to_model

    if spans_profile.name == "live-server":  # an openpi server: no spans to read the stages from
        raise VlatimeError("--env lift with --server needs a vlatime server: it reads the stages from its spans")
    require("robosuite", "env")
    chunk = int(spans_profile.model.tokens.get("chunk", 10))
    name, params = PATTERN_RUNS[pattern]
    args = dict(
        actions=max(50, int(req.samples) * chunk),
        execute="measured",
        faults=(),
        client_cores=[],
        seed=req.seed,
        timeout_s=1800.0,
        reply_timeout_ms=10_000.0,
        model=spans_profile.model.name,
        preset=spans_profile.model.preset,
        server_cores=[],
    )
    with tempfile.TemporaryDirectory(prefix="vlatime-served-") as tmp:
        base = spans_profile.save(Path(tmp) / "spans.json")
        paths = served.measure(base, req.url, Path(tmp), {pattern: (name, fit_to_model(name, params, chunk))}, args)
        return load_profile(paths[pattern])
