"""How well the simulator reproduces a real run: three columns per metric.

- **measured**: the real run, measured by `metrics.compute`;
- **replay**: the simulator fed the run's own stage durations in order
  (`convert.replay_profile`): the same timing, so any difference is the
  scheduling rules' (or a stage the profile lacks);
- **predicted**: the simulator on the profile alone, over several seeds: what
  a team would have been told before running anything;
- **at run speed**: the same prediction with each stage's distribution scaled
  to the mean the run measured (`at_run_speed`): the profile's shapes and the
  rules, at the speed the machine actually ran. It separates a prediction's
  two sources of error, the machine's speed and everything else.

Each row gives the error of replay and prediction against the measurement
in %, and the distributions behind the percentiles (idle gaps, staleness)
get a two-sample Kolmogorov-Smirnov test.

A prediction is only as good as the profile's stage times still hold: on a
shared machine the same observe can take 1.5x longer an hour later, with no
change in the load average. `stage_drift` measures that from the run itself
(the server's own spans against the profile), so a prediction that misses
because the machine changed speed says so instead of blaming the rules.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from vlatime.timeline.metrics import Executions, Metrics

#: (row label, how to read it from Metrics); every row is compared.
ROWS: tuple[tuple[str, Callable[[Metrics], float]], ...] = (
    ("T_action_ms", lambda m: m.T_action_ms),
    ("T_halt_ms", lambda m: m.T_halt_ms),
    ("O_ge_ms", lambda m: m.O_ge_ms),
    ("O_oe_ms", lambda m: m.O_oe_ms),
    ("halts_per_100_actions", lambda m: m.halts_per_100_actions),
    ("idle_gap_p50_ms", lambda m: m.idle_gap_ms["p50"]),
    ("idle_gap_p95_ms", lambda m: m.idle_gap_ms["p95"]),
    ("staleness_mean_ms", lambda m: m.staleness_ms["mean"]),
    ("staleness_p95_ms", lambda m: m.staleness_ms["p95"]),
    ("accelerator_utilisation", lambda m: m.accelerator_utilisation),
)

#: Stages whose speed in a run is set against the profile's.
DRIFT_STAGES = (
    "observe",
    "observe_vision",
    "expert_step",
    "expert_step_chunk",
    "guided_step",
    "predictor",
    "execute",
    "transport",
    "reply_transport",
    "send",
)
#: The model's stages, whose drift marks a run (`PipelineCheck.drifted`).
MODEL_STAGES = ("observe", "expert_step", "expert_step_chunk", "guided_step")
#: A stage whose mean in the run is further than this from the profile's
#: makes the prediction compare two speeds of the machine.
DRIFT = 0.10

#: The targets of the validation issue, as relative errors.
TARGETS = {"replay": {"T_action_ms": 0.02, "T_halt_ms": 0.05}, "predicted": {"T_action_ms": 0.05, "T_halt_ms": 0.15}}
TARGETS["at_run_speed"] = TARGETS["predicted"]
#: A T_halt under this share of T_action is a robot that does not halt to speak of: the
#: relative error of a near-zero mean says nothing, so there both sides under it meet the target.
NEGLIGIBLE_HALT = 0.01


def error(value: float, measured: float) -> float:
    """Relative error of `value` against `measured` (nan where both are 0)."""
    if measured == 0:
        return 0.0 if value == 0 else float("inf")
    return (value - measured) / abs(measured)


def stage_drift(
    durations: dict[str, list[float]], stages, idle_before: Optional[Sequence[float]] = None, sends_in_actions: int = 0
) -> dict[str, float]:
    """Each stage's mean duration in a real run over its mean in the profile,
    less one (+0.5: the run's stage took 1.5x the profile's), for the stages
    the run measured. A streamed forward counts what the server spends
    per action, the frame's send included, as the replay does. Where the profile
    holds cold steps apart (`execute_cold`) and `idle_before` gives each action's
    idle time before its step, execute is set against the profile's mean for the
    run's own mix of cold and warm steps; where it has `send`, with the `sends_in_actions`
    sends the run's actions held (an action's span holds a send made before its step)."""
    out = {}
    for name in DRIFT_STAGES:
        xs, dist = durations.get(name), getattr(stages, name, None)
        if xs and dist is not None and dist.mean() > 0:
            expected = _expected(name, xs, stages, idle_before)
            send = getattr(stages, "send", None)
            if name == "execute" and send is not None:
                expected += send.mean() * sends_in_actions / len(xs)
            out[name] = float(np.mean(xs)) / expected - 1.0
    return out


def _expected(name: str, xs, stages, idle_before) -> float:
    from vlatime.profile.schema import COLD_IDLE_MS

    warm = getattr(stages, name).mean()
    cold = getattr(stages, "execute_cold", None)
    if name != "execute" or cold is None or idle_before is None or len(idle_before) != len(xs):
        return warm
    n_cold = sum(1 for g in idle_before if g >= COLD_IDLE_MS)
    return (n_cold * cold.mean() + (len(xs) - n_cold) * warm) / len(xs)


def at_run_speed(profile, drift: dict[str, float]):
    """`profile` with each stage in `drift` scaled by 1 + its drift: the
    profile's distribution shapes at the run's mean stage times (cold steps
    with the warm ones: execute's drift is set against the run's mix of both)."""
    st = profile.stages
    upd = {k: getattr(st, k).scaled(1.0 + d) for k, d in drift.items() if getattr(st, k, None) is not None}
    if "execute" in drift and st.execute_cold is not None:
        upd["execute_cold"] = st.execute_cold.scaled(1.0 + drift["execute"])
    return profile.model_copy(update={"stages": st.model_copy(update=upd), "name": f"{profile.name} (at run speed)"})


def idle_gaps(ex: Executions) -> np.ndarray:
    """The halts after the first action (the sample behind the idle-gap percentiles)."""
    halted = ex.halted.copy()
    if halted.size:
        halted[0] = False
    return ex.wait_before[halted]


def ks(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Two-sample Kolmogorov-Smirnov statistic and p-value (nan when a side is empty)."""
    if a.size == 0 or b.size == 0:
        return float("nan"), float("nan")
    from scipy.stats import ks_2samp

    res = ks_2samp(a, b)
    return float(res.statistic), float(res.pvalue)


@dataclass
class Fidelity:
    """One pipeline's comparison: rows of (metric, measured, replay, predicted mean/min/max)."""

    pipeline: str
    rows: list[dict]
    ks: dict[str, dict[str, float]]

    def meets(self, column: str) -> dict[str, bool]:
        """Whether each targeted metric is within the issue's target for `column`; a T_halt that
        is negligible on both sides (`NEGLIGIBLE_HALT`) meets it whatever its relative error."""
        by = {r["metric"]: r for r in self.rows}
        out = {k: abs(by[k].get(f"{column}_error", float("nan"))) <= tol for k, tol in TARGETS[column].items()}
        if "T_halt_ms" in out and "T_action_ms" in by:
            scale = NEGLIGIBLE_HALT * by["T_action_ms"]["measured"]
            halt = by["T_halt_ms"]
            out["T_halt_ms"] |= halt["measured"] <= scale and halt.get(column, float("nan")) <= scale
        return out


def compare(
    pipeline: str,
    measured: Metrics,
    replay: Metrics,
    predicted: Sequence[Metrics],
    ex_measured: Executions,
    ex_replay: Executions,
    ex_predicted: Executions,
    retimed: Sequence[Metrics] = (),
) -> Fidelity:
    """The rows and KS tests of one pipeline; `retimed` are the predictions at run speed."""
    rows = []
    for name, read in ROWS:
        m, r = read(measured), read(replay)
        ps = np.array([read(p) for p in predicted])
        row = {
            "metric": name,
            "measured": m,
            "replay": r,
            "replay_error": error(r, m),
            "predicted": float(ps.mean()),
            "predicted_min": float(ps.min()),
            "predicted_max": float(ps.max()),
            "predicted_error": error(float(ps.mean()), m),
        }
        if retimed:
            rt = float(np.mean([read(p) for p in retimed]))
            row.update({"at_run_speed": rt, "at_run_speed_error": error(rt, m)})
        rows.append(row)
    tests = {}
    for what, get in (("idle_gap", idle_gaps), ("staleness", lambda ex: ex.staleness_ms)):
        d_r, p_r = ks(get(ex_measured), get(ex_replay))
        d_p, p_p = ks(get(ex_measured), get(ex_predicted))
        tests[what] = {"replay_D": d_r, "replay_p": p_r, "predicted_D": d_p, "predicted_p": p_p}
    return Fidelity(pipeline, rows, tests)
