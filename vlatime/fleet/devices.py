"""The capacity question on devices nobody has bought: one fleet study per what-if device.

`device_capacity(["a800", "l4"], "afm+aeo", "1..16", targets=["T_action_ms<=50"])`
derives each device's profile from the source profile (`vlatime.whatif`:
calibrated on the source, each stage predicted from its FLOPs, bytes and
launches on the device), with the device's batch curves at the batch sizes
the fleets can form (`vlatime.whatif.batch`: weights read once per batch,
activations and a KV cache per member), and runs the same study on each:
the same robots, pipelines, policies, targets and seeds (`vlatime.fleet.study`).

A batch the device's memory cannot hold is never formed: each policy's batch
is capped at the largest size that fits (`continuous` becomes `continuous:B`,
`static:8:T` becomes `static:B:T`), and a device where not even one robot's
passes fit is listed as not fitting. `DeviceCapacity.rows()` is the capacity
table: one row per device and policy, with the numbers at the capacity.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Mapping, Optional, Sequence, Union

from vlatime.errors import VlatimeError
from vlatime.fleet.schedulers import Batching, parse_batchings
from vlatime.fleet.study import FleetStudy, _sizes, fleet

#: The most devices one call compares.
MAX_DEVICES = 16


def curve_sizes(top: int) -> list[int]:
    """The batch sizes a curve needs for fleets of up to `top` robots: the powers of two below
    `top`, and `top` itself (between them the profile interpolates)."""
    sizes, b = {1, top}, 2
    while b < top:
        sizes.add(b)
        b *= 2
    return sorted(sizes)


def capped(b: Batching, fits: int, robots: int) -> Batching:
    """`b` with its batch no larger than `fits`, the largest one the device's memory holds,
    where fleets of up to `robots` robots would form a larger one."""
    if b.largest(robots) <= fits:
        return b
    return replace(b, size=fits)


@dataclass
class DeviceCapacity:
    """One device's study (None where the policy does not fit it) and the largest batch it holds."""

    device: str
    profile: str
    max_batch: int
    study: Optional[FleetStudy]
    why: str = ""

    def rows(self) -> list[dict]:
        """Per policy: the capacity under the study's targets and the fleet's numbers there
        (at the smallest fleet where none meets them)."""
        if self.study is None:
            return [dict(device=self.device, batching="-", max_batch=0, capacity=None, fits=False, why=self.why)]
        out = []
        by = {(r["batching"], r["robots"]): r for r in self.study.summary()}
        for b, cap in self.study.capacity().items():
            at = by[(b, cap if cap is not None else min(self.study.sizes))]
            out.append(
                dict(
                    device=self.device,
                    batching=b,
                    max_batch=self.max_batch,
                    capacity=cap,
                    fits=True,
                    robots_at=at["robots"],
                    T_action_ms=at["T_action_ms"],
                    T_halt_ms=at["T_halt_ms"],
                    deadline_misses_per_100_actions=at["deadline_misses_per_100_actions"],
                    accelerator_utilisation=at["accelerator_utilisation"],
                    batch_mean=at["batch_mean"],
                    why="",
                )
            )
        return out


def parse_devices(devices: Union[str, Sequence[str]]) -> list[str]:
    """`--device a800,l4`: the names, in order, none repeated (checked against the catalogue by the what-if)."""
    names = [d.strip() for d in (devices.split(",") if isinstance(devices, str) else devices)]
    if not names or any(not d for d in names):
        raise VlatimeError(f"--device {','.join(names)!r}: name each device, separated by commas")
    if len(set(names)) != len(names):
        raise VlatimeError("--device names a device twice")
    if len(names) > MAX_DEVICES:
        raise VlatimeError(f"--device names {len(names)} devices, more than the {MAX_DEVICES} one call compares")
    return names


def _derive(device: str, profile, sizes: list[int], control_hz: Optional[float]):
    """The device's what-if profile with its batch curves, and the largest batch it holds;
    (None, 0, why) where the policy does not fit it."""
    from vlatime.whatif.batch import batch_curves
    from vlatime.whatif.derive import DoesNotFit, whatif

    try:
        w = whatif(profile, device=device, control_hz=control_hz)
    except DoesNotFit as e:
        return None, 0, str(e)
    curves = batch_curves(w, sizes)
    if curves.max_fitting == 0:
        return None, 0, f"not even one robot's passes fit {device}'s memory"
    return curves.on(w.profile), curves.max_fitting, ""


def device_capacity(
    devices: Union[str, Sequence[str]],
    pipeline: str,
    robots: Union[int, str, Sequence[int]],
    targets: Sequence[str],
    profile=None,
    batching: Union[str, Sequence[str]] = ("fifo", "continuous"),
    control_hz: Optional[float] = None,
    execute: str = "measured",
    stagger: Union[float, str] = 0.0,
    actions: int = 2000,
    seeds: Union[int, str, Sequence[int]] = 1,
    params: Optional[Mapping[str, Any]] = None,
    network=None,
    robot_cores: Optional[int] = None,
) -> list[DeviceCapacity]:
    """The study of `fleet()` on each of `devices`' what-if profiles, derived from `profile`
    (see the module docstring); `targets` decide each capacity and must be given."""
    names = parse_devices(devices)
    if not targets:
        raise VlatimeError("--device answers the capacity question: give --target too (e.g. 'T_action_ms<=50')")
    policies = parse_batchings(batching)
    sizes = curve_sizes(max(_sizes(robots)))
    derived = [(d, *_derive(d, profile, sizes, control_hz)) for d in names]  # every device checked first
    out = []
    for d, prof, fits, why in derived:
        if prof is None:
            out.append(DeviceCapacity(d, "", 0, None, why))
            continue
        labels = list(dict.fromkeys(capped(b, fits, sizes[-1]).label for b in policies))
        study = fleet(
            pipeline, robots, prof, control_hz, execute, labels, "measured", stagger, list(targets), actions, seeds,
            params, False, network, robot_cores,
        )  # fmt: skip
        out.append(DeviceCapacity(d, prof.name, fits, study))
    return out
