"""`whatif()`: carry a profile to another model size, another device, or both.

With a source profile, the efficiencies are calibrated on it (on the device it
was measured on) and every latency stage is predicted for the target model on
the target device; without one, the target device's documented defaults apply
(an estimate from the catalogue alone). The result is a derived profile
(`source.kind = "derived"`, citing the model, the device and the calibration)
that `simulate`, `report` and `sweep` take as they are.

What the derived profile holds:

- observe, observe_vision, expert_step, expert_step_chunk, guided_step and
  predictor, predicted. The predictor is the network alone, on the embedding
  observe computes (the schema's meaning: the simulator charges observe_vision
  before it), even where a measured source timed it with its own vision pass.
  A stage the source measured keeps its distribution's shape, scaled so its
  median is the prediction; the others are constant;
- execute and transport from the source, which no device changes (the robot
  and the link); without a source, execute is one control period and
  transport 0;
- denoise_steps from the target model's configuration.

A policy that does not fit the device's memory gets no latency: `DoesNotFit`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Optional, Union

from vlatime.components.policies.presets import MODELS, PRESET_NAMES, spec
from vlatime.errors import VlatimeError
from vlatime.profile.distributions import Constant
from vlatime.profile.machine import cpu_model
from vlatime.profile.schema import Derived, Hardware, Model, Profile, Stages, load_profile
from vlatime.whatif.calibrate import (
    Calibration,
    calibrate,
    cost_key,
    defaults,
    distribution_median,
    stage_median,
    transfer,
)
from vlatime.whatif.cost import stage_costs
from vlatime.whatif.devices import CPU, Device, find, source_text
from vlatime.whatif.devices import device as find_device
from vlatime.whatif.latency import FAMILIES, Prediction, predict
from vlatime.whatif.memory import Footprint, footprint, policy_params

PREDICTED = ("observe", "observe_vision", "expert_step", "expert_step_chunk", "guided_step", "predictor")
"""The stages a what-if predicts, in profile order."""
DEFAULT_CONTROL_HZ = 20.0


class DoesNotFit(VlatimeError):
    """The policy's weights, KV cache and activations exceed the device's usable memory."""

    def __init__(self, message: str, footprint: Footprint, device: Device):
        super().__init__(message)
        self.footprint = footprint
        self.device = device


@dataclass
class StageRow:
    """One predicted stage: its cost, the prediction, and the source's median where it has one."""

    stage: str
    family: str
    flops: float
    bytes: float
    launches: int
    prediction: Prediction
    source_ms: Optional[float] = None


@dataclass
class WhatIf:
    """A what-if: the derived profile, how each stage was predicted, and the memory check."""

    profile: Profile
    device: Device
    calibration: Calibration
    footprint: Footprint
    efficiencies: dict = field(default_factory=dict)
    """The efficiencies used on the target per family: the calibration's where it carries, else the defaults."""
    rows: list[StageRow] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    source: Optional[Device] = None
    """The device the source profile was measured on (None: an estimate from the catalogue alone)."""
    warnings: list[str] = field(default_factory=list)
    """Efficiencies fitted onto a bound of their range, where they carry to the target (`calibrate.on_bounds`)."""


ProfileLike = Union[None, str, "os.PathLike[str]", Profile]


def source_device(profile: Profile, name: Optional[str] = None, cpu_cache: bool = False) -> tuple[Device, bool]:
    """The device a profile was measured on, and whether it is this machine's CPU:
    `name` if given, else the catalogued one its hardware names, else this
    machine if the profile's CPU is this one's.

    Another machine's CPU is refused: calibrating its timings against this CPU's
    peaks fits efficiencies that describe neither."""
    if name is not None:
        return find_device(name, cpu_cache), name.strip().lower() == CPU
    found = find(profile.hardware.accelerator)
    if found is not None:
        return found, False
    here = cpu_model()
    if profile.hardware.device == "cpu" and profile.hardware.accelerator == here:
        return find_device(CPU, cpu_cache), True
    raise VlatimeError(
        f"profile {profile.name!r} was measured on {profile.hardware.accelerator!r}, which is neither "
        f"this machine ({here}) nor in the device catalogue: name its device with --from-device "
        "(a catalogue name, or a device file: vlatime whatif --device cpu --cpu-cache on that machine "
        "writes one)"
    )


def _check_model(model: str, preset: str) -> None:
    if model not in MODELS:
        raise VlatimeError(f"unknown model {model!r} (choose from {', '.join(MODELS)})")
    if preset not in PRESET_NAMES:
        raise VlatimeError(f"unknown preset {preset!r} (choose from {', '.join(PRESET_NAMES)})")


def _resolve(profile: ProfileLike) -> Optional[Profile]:
    if profile is None or isinstance(profile, Profile):
        return profile
    return load_profile(profile)


def _stages(rows: list[StageRow], src: Optional[Profile], target_spec, control_hz: float) -> Stages:
    """The derived stages: predicted ones (source shapes scaled), the robot's execute (and its
    cold steps) and transport carried."""
    upd = {}
    for r in rows:
        dist = getattr(src.stages, r.stage, None) if src is not None else None
        med = distribution_median(dist) if dist is not None and cost_key(src, r.stage) == r.stage else None
        if med and not isinstance(dist, Constant):
            upd[r.stage] = dist.scaled(r.prediction.ms / med)
        else:
            upd[r.stage] = Constant(value_ms=r.prediction.ms)
    if src is not None:
        robot = {k: getattr(src.stages, k) for k in ("execute", "execute_cold", "send", "transport")}
        upd.update(robot)  # the robot and its link are not the device's
    else:
        upd.update(execute=Constant(value_ms=1000.0 / control_hz), transport=Constant(value_ms=0.0))
    return Stages(denoise_steps=target_spec.denoise_steps, **upd)


def whatif(
    profile: ProfileLike = None,
    model: Optional[str] = None,
    preset: Optional[str] = None,
    device: Optional[str] = None,
    dtype: Optional[str] = None,
    from_device: Optional[str] = None,
    control_hz: Optional[float] = None,
    cpu_cache: bool = False,
) -> WhatIf:
    """Predict every latency stage of `model`/`preset` on `device`.

    `profile` (a path or a Profile) is the measured source to calibrate on;
    without it, `model` and `device` give an estimate from the catalogue alone
    (the device's defaults); with neither, the shipped default profile is the
    source. Unset target fields default to the source's.
    `from_device` names the source's device where its hardware record does not.
    `control_hz` sets the derived profile's control period (default: the
    source's, else 20 Hz). Raises `DoesNotFit` when the policy does not fit.
    """
    # No profile and no model: the shipped default profile is the source, as for every command.
    src = _resolve(profile) if profile is not None or model is not None else load_profile(None)
    if src is None and device is None:
        raise VlatimeError("an estimate from the catalogue alone (no --profile) needs --device")
    if control_hz is not None and not (math.isfinite(control_hz) and control_hz > 0):
        raise VlatimeError(f"--control-hz must be a finite number > 0, got {control_hz}")
    if model is not None and model not in MODELS:
        raise VlatimeError(f"unknown model {model!r} (choose from {', '.join(MODELS)})")
    model = model if model is not None else src.model.name
    if preset is None:
        preset = src.model.preset if src is not None and model == src.model.name else "full"
    _check_model(model, preset)
    if dtype is None:
        dtype = src.hardware.dtype if src is not None and src.hardware.dtype else "bf16"
    src_dev, src_here = None, False
    if src is not None:
        _check_model(src.model.name, src.model.preset)
        src_dev, src_here = source_device(src, from_device, cpu_cache)
        cal = calibrate(src, spec(src.model.name, src.model.preset), src_dev, src.hardware.dtype or "bf16")
    target = _target(device, src_dev, src_here, cpu_cache)
    if src is None:
        cal = defaults(target)
    target_spec = spec(model, preset)
    fp = footprint(target_spec, dtype)
    if not fp.fits(target):
        raise DoesNotFit(f"{model} {preset} ({dtype}) does not fit on {target.id}: {fp.describe(target)}", fp, target)
    families, note = transfer(cal, target)
    warnings = cal.warnings if families is cal.families else []
    costs = stage_costs(target_spec, dtype)
    # The source's medians stand beside the predictions where they measure the same thing.
    same = src is not None and (src.model.name, src.model.preset) == (model, preset)
    rows = []
    for st in PREDICTED:
        c = costs[st]
        med = stage_median(src, st) if same and cost_key(src, st) == st else None
        rows.append(
            StageRow(
                st, FAMILIES[st], c.flops, c.bytes, c.launches, predict(c, target, families[FAMILIES[st]], dtype), med
            )
        )
    hz = control_hz or (
        1000.0 / src.control_period_ms if src is not None and src.control_period_ms else DEFAULT_CONTROL_HZ
    )
    prof = _derived_profile(src, model, preset, dtype, target, cal, families, rows, target_spec, hz)
    return WhatIf(prof, target, cal, fp, families, rows, [note] if note else [], src_dev, warnings)


def _target(device: Optional[str], source: Optional[Device], source_here: bool, cpu_cache: bool) -> Device:
    """The target: `device`, or without one the source's own device (only the model or size changes);
    `cpu` is this machine, measured once even when it is the source too."""
    if device is None:
        return source
    if source_here and device.strip().lower() == CPU:
        return source
    return find_device(device, cpu_cache)


def _derived_profile(
    src, model, preset, dtype, target: Device, cal: Calibration, families, rows, target_spec, hz: float
) -> Profile:
    effs = "; ".join(f"{fam}: {e.describe()}" for fam, e in families.items())
    citation = (
        f"vlatime whatif: {model} {preset} ({dtype}) on {target.label}, predicted from the model's configuration "
        f"with latency = max(compute / e_c, memory / e_m) + launches x overhead. Device: {source_text(target)}. "
        f"Calibration: {cal.source}: {effs}"
    )
    sizes = {
        "images": target_spec.images,
        "image": target_spec.vision.tokens,
        "text": target_spec.text_tokens,
        "state": target_spec.state_tokens,
        "prefix": target_spec.prefix_tokens,
        "chunk": target_spec.chunk,
        "action_dim": target_spec.action_dim,
    }
    notes = (
        "Not measured. Each stage's cost (FLOPs, bytes, launches) is counted from the configuration "
        "(vlatime.whatif.cost); the predictor is its network alone (observe_vision holds the vision pass it reads). "
        + (
            "execute and transport are carried from the source profile."
            if src is not None
            else f"execute is one control period at {hz:g} Hz; transport 0."
        )
    )
    return Profile(
        name=f"{model}-{preset}-{target.id}-whatif",
        model=Model(name=model, preset=preset, params=policy_params(target_spec), tokens=sizes),
        hardware=Hardware(accelerator=target.label, device="cpu" if target.kind == "cpu" else "cuda", dtype=dtype),
        source=Derived(citation=citation, notes=notes),
        stages=_stages(rows, src, target_spec, hz),
        accelerator_concurrent=src.accelerator_concurrent if src is not None else False,
        control_period_ms=1000.0 / hz,
    )
