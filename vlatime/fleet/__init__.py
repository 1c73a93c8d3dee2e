"""Step 2 for many robots: N robots on one policy server, with batching.

A sibling of `vlatime.simulate`, as vidur's config optimiser is of its
simulator: every robot runs its own pipeline's rules unchanged, on the
simulator's own robot and policy server (`vlatime.simulate.engine`), and
the robots' servers share one accelerator under a batching policy.

- `spec`: what a fleet is (sizes, pipeline groups, control rates, starts, targets);
- `schedulers`: the batching policies, one module each, on the hook of `schedulers.base`;
- `costs`: what a batch's iteration lasts (the profile's batch curves, `vlatime.profile.batch`);
- `seeds`: the fleet's random streams;
- `world`: the robots on one clock; `metrics`: what is measured of them;
- `closed_form`: N identical robots on a fifo server, exactly;
- `run`: one fleet once (`simulate_fleet`); `study`: the sizes, policies and
  seeds of `vlatime fleet`, and the capacity (`fleet`).
"""

from vlatime.fleet.study import FleetStudy, fleet

__all__ = ["FleetStudy", "fleet"]
