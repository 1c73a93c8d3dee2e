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
    batch: Optional[str] = None,
) -> None:
    """Everything `vlatime profile` does: validate, then describe or measure and write, and print;
    with `server` (a ws:// URL), profile that running policy server instead (`profile.live`)."""
    one_of("format", fmt, FORMATS)
    if server is not None:
        if model is not None or describe or batch is not None:
            raise VlatimeError("--server profiles a running server: give it without --model, --describe and --batch")
        return live_main(server, samples, warmup, out, fmt)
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


def live_main(server: str, samples: int | str = 10, warmup: int | str = 2, out=None, fmt: str = "table") -> None:
    """Everything `vlatime profile --server` does: check, time, write atomically, print."""
    req = live_request(server, samples, warmup, out)
    profile = measure_live(req)
    path = profile.save(req.output_path)
    print(profile_summary(profile, summary(profile), path, fmt), end="")
