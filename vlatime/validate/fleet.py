"""`vlatime validate --robots N`: fleets of real robot clients on one policy server, against the fleet simulator.

For each batching policy (`--batching`) the policy server runs with it
(`vlatime serve --batching`, pinned to the server's cores), and for each
pipeline and fleet size N (`--robots`) N robot clients run that pipeline at
once: each in a process of its own (robosuite Lift, its own seed), pinned to
the robots' cores, and all started together (each connects, says it is
ready, and starts at the word). The cores go as far as the machine allows:
on two cores the server has core 1 and the robots share core 0, so N robots
also share one core's time for their env.steps, which robots of a real fleet
(a computer each) do not.

With `--network PRESET` every robot connects through the network emulator
(`vlatime.validate.netem`, a process on the robots' cores), which delays,
jitters and drops each frame as the link says and logs what it did; the
prediction crosses the same link in the simulator.

The prediction profile is measured first (as `vlatime validate` does: the
in-process profile, here with batch curves up to the largest fleet, then the
served profile of each message pattern through each server, just before its
fleets run); each fleet's checks are `vlatime.validate.fleetcheck`'s. Every fleet's runs are
kept under `runs/<pipeline>/<batching>/x<N>/robot-<i>/` and reused by a rerun
with the same spec, so a validation cut off keeps its finished fleets.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

from vlatime.checks import one_of
from vlatime.dtypes import CHOICES as DTYPES
from vlatime.errors import VlatimeError
from vlatime.profile.schema import load_profile
from vlatime.runtime import logs
from vlatime.runtime.client.client import ClientSpec
from vlatime.simulate.run import check_actions, run_label, slug
from vlatime.validate import inputs, supervise
from vlatime.validate.fleetcheck import FleetCheck, batch_stats, check_fleet, served_curves
from vlatime.validate.run import fit_to_model, model_chunk, prediction_profiles, run_timeout
from vlatime.validate.supervise import ServerProcess, free_port, stop_on_sigterm


@dataclass
class FleetValidation:
    """Every fleet that ran, and what did not."""

    out: Path
    profile: str
    model: str
    preset: str
    execute: str
    actions: int
    network: Optional[str]
    fleets: list[FleetCheck]
    failures: dict[str, str]
    cores: dict = field(default_factory=dict)
    files: list[str] = field(default_factory=list)


def curve_sizes(robots: Sequence[int]) -> list[int]:
    """The batch sizes a profile is measured at for fleets of `robots`: the powers of two below
    the largest fleet, and the largest itself (`vlatime.fleet.devices.curve_sizes`)."""
    from vlatime.fleet.devices import curve_sizes as up_to

    return up_to(max(robots))


def check_options(robots, batchings, network):
    """`--robots`, `--batching` and `--network` checked: (sizes, policy labels, link or None)."""
    from vlatime.fleet.schedulers import parse_batchings
    from vlatime.fleet.spec import parse_sizes
    from vlatime.runtime.server import batching as serve_batching
    from vlatime.simulate.network import load_network

    sizes = parse_sizes(",".join(map(str, robots)) if isinstance(robots, (list, tuple)) else robots)
    policies = [b.label for b in parse_batchings(batchings)]
    for label in policies:
        serve_batching.parse(label)
    link = load_network(network) if network is not None and network != "none" else None
    return sizes, policies, link


def _fleet_args(args: dict, batching: str, robots: int, network) -> dict:
    return {**args, "batching": batching, "robots": robots, "network": getattr(network, "id", None)}


def _specs(folder: Path, name: str, params: dict, uri: str, prof_path: Path, robots: int, args: dict):
    """The robots' client specs and folders; whether all of them already finished with this spec."""
    specs, folders, keys = [], [], []
    for i in range(robots):
        f = folder / f"robot-{i}"
        f.mkdir(parents=True, exist_ok=True)
        spec = ClientSpec(
            pipeline=name,
            params=params,
            profile=str(prof_path),
            uri=uri,
            actions=args["actions"],
            execute=args["execute"],
            log=str(f / "client.jsonl"),
            result=str(f / "result.json"),
            cores=list(args["client_cores"]) or None,
            seed=args["seed"] + i,
            reply_timeout_ms=args["reply_timeout_ms"],
            wait_for_go=True,
        )
        specs.append(spec)
        folders.append(f)
        keys.append({**inputs.run_key(spec, args), **{k: args[k] for k in ("batching", "robots", "network")}})
    return specs, folders, keys, all(inputs.reusable(f, k) for f, k in zip(folders, keys))


def _emulator(folder: Path, upstream: str, network, args: dict):
    """The network emulator for one fleet, started and ready: (its process, its uri)."""
    import subprocess

    from vlatime.validate.netem import command

    port = free_port()
    err = open(folder / "netem.stderr", "ab")
    proc = subprocess.Popen(
        command(port, upstream, network, str(folder / "netem.jsonl"), args["seed"]),
        stdout=subprocess.DEVNULL,
        stderr=err,
        preexec_fn=supervise.pinned(args["client_cores"]),
    )
    err.close()
    supervise.wait_ready("127.0.0.1", port, 60, proc, stderr_path=folder / "netem.stderr")
    return proc, f"ws://127.0.0.1:{port}"


def run_fleet(folder: Path, name: str, params: dict, server, prof_path: Path, robots: int, network, args: dict):
    """One fleet's real runs (unless they finished with the same spec); returns the robots'
    logs and the load before and after, or raises `VlatimeError` naming what failed."""
    import json

    from vlatime.atomic import write_text

    specs, folders, keys, done = _specs(folder, name, params, server.uri, prof_path, robots, args)
    load_file = folder / "load.json"
    if not done:
        for f, key in zip(folders, keys):
            for old in (f / "result.json", f / "client.jsonl", logs.stored(f / "client.jsonl")):
                old.unlink(missing_ok=True)
            write_text(f / "run.json", json.dumps(key, indent=1, sort_keys=True) + "\n")
        proxy = None
        if network is not None:
            (folder / "netem.jsonl").unlink(missing_ok=True)
            proxy, uri = _emulator(folder, server.uri, network, args)
            specs = [s.model_copy(update={"uri": uri}) for s in specs]
        before = os.getloadavg()[0]
        try:
            whys = supervise.run_clients(specs, folders, args["client_cores"], args["timeout_s"])
        finally:
            if proxy is not None:
                proxy.terminate()
                proxy.wait(timeout=10)
        write_text(load_file, json.dumps({"before": before, "after": os.getloadavg()[0]}) + "\n")
        failed = [f"robot {i}: {w}" for i, w in enumerate(whys) if w is not None]
        if failed:
            raise VlatimeError("; ".join(failed))
        for f in folders:
            logs.compress(f / "client.jsonl")
        if network is not None:
            logs.compress(folder / "netem.jsonl")
    load = json.loads(load_file.read_text())
    return [logs.stored(f / "client.jsonl") for f in folders], load["before"], load["after"]


def _window(run_logs) -> tuple[int, int]:
    """The span of a fleet's runs, from the first start to the last end (monotonic ns)."""
    starts, ends = [], []
    for p in run_logs:
        for r in logs.read(p):
            if r.get("kind") == "start":
                starts.append(int(r["t0_ns"]))
            elif r.get("kind") == "end":
                ends.append(int(r["t_ns"]))
    return min(starts), max(ends) if ends else max(starts)


def _server(out: Path, batching: str, args: dict, dtype: str) -> ServerProcess:
    port, runs = free_port(), out / "runs" / slug(batching)
    cmd = supervise.serve_command(
        args["model"],
        args["preset"],
        port,
        cores=args["server_cores"],
        dtype=dtype,
        log=str(runs / "server.jsonl"),
        batching=batching,
    )
    return ServerProcess(cmd, "127.0.0.1", port, runs / "server.stderr")


def _one_server(batching: str, runs, sizes, network, out: Path, prof_path: Path, prof, args, dtype, state, progress):
    """Every pipeline's fleets on one server with `batching`, after the prediction profiles
    measured on that server (`state[batching]`, under `runs/<batching>/`)."""
    server = _server(out, batching, args, dtype)
    pending = []
    try:
        server.start()
        chunk = model_chunk(server)
        fitted = []  # a small model's chunk can make two rows one configuration
        for n, p in runs:
            if (n, fit_to_model(n, p, chunk)) not in fitted:
                fitted.append((n, fit_to_model(n, p, chunk)))
        # Measured on this server, just before its fleets: a shared machine's speed moves within minutes.
        where = out / "runs" / slug(batching)
        state[batching] = prediction_profiles(fitted, server, prof_path, prof, where, args, chunk, progress)
        for name, params in fitted:
            for n in sizes:
                label = f"{run_label(name, params)}, {batching}, {n} robot{'s' * (n > 1)}"
                label += f", {network.id}" if network is not None else ""
                if progress:
                    progress(label)
                folder = out / "runs" / slug(run_label(name, params)) / slug(batching) / f"x{n}"
                try:
                    run_logs, before, after = run_fleet(
                        folder, name, params, server, prof_path, n, network, _fleet_args(args, batching, n, network)
                    )
                except VlatimeError as e:
                    state["failures"][label] = str(e)
                    continue
                pending.append((label, name, params, run_logs, before, after))
    finally:
        server.stop()
    server_log = out / "runs" / slug(batching) / "server.jsonl"
    if server_log.exists():
        logs.compress(server_log)
    return pending, logs.stored(server_log)


def _all_fleets(policies, runs, sizes, link, out_path: Path, prof_path: Path, prof, args, dtype, state, progress):
    """Every fleet under every policy, run and checked."""
    from vlatime.simulate.pipelines import pattern_of

    serving = inputs.serving_dtype(prof, dtype)
    fleets = []
    for batching in policies:
        pending, server_log = _one_server(
            batching, runs, sizes, link, out_path, prof_path, prof, args, serving, state, progress
        )
        for label, name, params, run_logs, before, after in pending:
            predict_from = served_curves(state[batching][pattern_of(name)], prof)
            check = check_fleet(
                label,
                name,
                params,
                batching,
                link,
                run_logs,
                predict_from,
                args["execute"],
                args["seeds"],
                robot_cores=len(args["client_cores"]),  # every robot is pinned to all of them
            )
            check.load_before, check.load_after = before, after
            check.window_ns = _window(run_logs)
            if server_log.exists():
                check.server_log = str(server_log)
                check.batches = batch_stats(server_log, *check.window_ns)
            fleets.append(check)
    return fleets


def validate_fleet(
    runs: Sequence[tuple[str, dict]],
    robots="1,2,4",
    batchings=("fifo", "continuous"),
    network: Optional[str] = None,
    model: str = "pi05",
    preset: str = "tiny",
    actions: int = 300,
    execute: str = "measured",
    profile: Optional[str] = None,
    out: Optional[str] = None,
    seeds: int = 20,
    server_cores: Sequence[int] = (1,),
    client_cores: Sequence[int] = (0,),
    seed: int = 0,
    progress=None,
    reply_timeout_ms: float = 10_000.0,
    dtype: str = "auto",
    profile_kind: str = "served",
) -> FleetValidation:
    """Validate fleets of each pipeline in `runs` at each size in `robots` under each of `batchings`
    (see the module docstring); `out` defaults to reports/fleet/<model>-<preset>."""
    from vlatime.components import MODELS, PRESET_NAMES
    from vlatime.validate.run import PROFILE_KINDS

    if model not in MODELS or preset not in PRESET_NAMES:
        raise VlatimeError(
            f"unknown model/preset {model}/{preset}; valid: {', '.join(MODELS)} / {', '.join(PRESET_NAMES)}"
        )
    if profile_kind not in PROFILE_KINDS:
        raise VlatimeError(f"unknown profile kind {profile_kind!r}; valid: {', '.join(PROFILE_KINDS)}")
    one_of("dtype", dtype, DTYPES)
    sizes, policies, link = check_options(robots, batchings, network)
    actions, seeds = check_actions(actions), inputs.check_seeds(seeds)
    server_cores = inputs.check_cores("--server-cores", server_cores)
    client_cores = inputs.check_cores("--client-cores", client_cores)
    inputs.check_installed()
    out_path = Path(out) if out is not None else Path("reports") / "fleet" / f"{model}-{preset}"
    with stop_on_sigterm():
        inputs.claim(out_path)
        prof_path = Path(profile) if profile else out_path / "profile.json"
        if not prof_path.is_file():
            if profile:
                raise VlatimeError(f"{profile}: profile not found")
            batch = curve_sizes(sizes) if max(sizes) > 1 and set(policies) != {"fifo"} else ()
            supervise.measure_profile(model, preset, prof_path, server_cores, dtype=dtype, batch=batch)
        prof = load_profile(prof_path)
        args = dict(
            actions=actions,
            execute=execute,
            faults=(),
            client_cores=client_cores,
            seeds=seeds,
            seed=seed,
            timeout_s=run_timeout(prof, actions) * max(sizes),
            reply_timeout_ms=reply_timeout_ms,
            model=model,
            preset=preset,
            server_cores=server_cores,
            profile_kind=profile_kind,
        )
        state: dict = {"failures": {}}
        fleets = _all_fleets(policies, runs, sizes, link, out_path, prof_path, prof, args, dtype, state, progress)
    cores = {"server": list(server_cores), "robots": list(client_cores), "emulator": list(client_cores)}
    return FleetValidation(
        out_path,
        prof.name,
        model,
        preset,
        execute,
        actions,
        getattr(link, "id", None),
        fleets,
        state["failures"],
        cores,
    )
