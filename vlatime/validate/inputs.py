"""What a validation checks before any work: its arguments, its folder, its
installs, the dtype it serves in, and whether a finished run can be reused.

A run is reused only when its recorded spec (`run.json`, `run_key`) equals
the new one, so a rerun into the same folder with other actions, faults or
cores runs again instead of reporting the old run under the new arguments.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Sequence

from vlatime.atomic import write_manifest
from vlatime.checks import require
from vlatime.dtypes import pick_dtype
from vlatime.errors import VlatimeError
from vlatime.manifest import VALIDATION, check_replaceable
from vlatime.runtime.client.client import ClientSpec


def run_key(spec: ClientSpec, args: dict) -> dict:
    """Everything that changes a real run's result: the client's spec but for
    where it connects and writes, the profile by its contents, the server, and
    what the client's log records (`LOG_FORMAT`)."""
    import hashlib

    from vlatime import __version__
    from vlatime.runtime.client.livelog import LOG_FORMAT

    key = spec.model_dump(mode="json", exclude={"uri", "log", "result", "profile"})
    key["profile_sha256"] = hashlib.sha256(Path(spec.profile).read_bytes()).hexdigest()
    return {
        **key,
        "model": args["model"],
        "preset": args["preset"],
        "server_cores": list(args["server_cores"]),
        "vlatime": __version__,
        "log_format": LOG_FORMAT,
    }


def reusable(folder: Path, key: dict) -> bool:
    """Whether the run in `folder` finished, with the spec `key` (`run.json`)."""
    try:
        return (folder / "result.json").is_file() and json.loads((folder / "run.json").read_text()) == key
    except (OSError, ValueError):
        return False


#: The most seeds a prediction's range takes: each is two simulations of the run's length.
MAX_SEEDS = 1000


def check_seeds(seeds) -> int:
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_SEEDS:
        raise VlatimeError(f"--seeds must be a whole number from 1 to {MAX_SEEDS}, got {seeds!r}")
    return seeds


def check_cores(flag: str, cores: Sequence[int]) -> list[int]:
    """`cores` if this process may run on every one of them (an empty list: no pinning)."""
    allowed = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else list(range(os.cpu_count() or 1))
    for c in cores:
        if isinstance(c, bool) or not isinstance(c, int) or c not in allowed:
            raise VlatimeError(
                f"{flag}: {c!r} is not a core this process may run on (allowed: {','.join(map(str, allowed))})"
            )
    return list(cores)


def claim(out: Path) -> None:
    """Make `out` the validation's folder, refusing one vlatime did not write or whose listed files
    someone changed (`vlatime.manifest`). Runs are written into it as they finish, so files the
    manifest does not list may be there (an interrupted validation's, or a user's): vlatime
    writes only its own names there and removes nothing else."""
    check_replaceable(out, VALIDATION, unlisted_ok=True, verb="write into")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise VlatimeError(f"cannot create folder {out}: {e.strerror or e}") from None
    # Until the report is written again its files change: the manifest lists them only at the end.
    write_manifest(out, VALIDATION, complete=False)


#: What a real run needs besides the simulator, each module with the extra that installs it.
NEEDS = (
    ("torch", "profile"),
    ("transformers", "profile"),
    ("robosuite", "env"),
    ("openpi_client", "transport"),
    ("websockets", "transport"),
    ("scipy", "validate"),
)


def serving_dtype(profile, dtype: str) -> str:
    """The dtype the server runs in: the profile's (a prediction from a bf16 profile
    says nothing of an fp32 server), which a given `dtype` must match; `auto` on a
    profile that records none picks for this CPU."""
    ran = profile.hardware.dtype
    if dtype == "auto":
        return ran or pick_dtype("cpu", "auto")[0]
    if ran is not None and ran != dtype:
        raise VlatimeError(
            f"--dtype {dtype}, but the profile {profile.name!r} ran in {ran}: "
            f"give --dtype {ran} (or auto), or a profile measured in {dtype}"
        )
    return dtype


def check_installed() -> None:
    for module, _ in NEEDS:
        require(module, "validate")  # the extra that installs all of them
