"""`vlatime validate`: pick the runs, run them for real beside the simulator, write the report folder."""

from __future__ import annotations

from vlatime.errors import VlatimeError
from vlatime.report.validation import write_validation
from vlatime.simulate.comparison import select_pipelines
from vlatime.validate import run


def validate(pipelines="all", model: str = "pi05", preset: str = "small", **settings) -> run.Validation:
    """Validate `pipelines` ('all' = the comparison rows, or names) with `settings`, the keyword
    arguments of `vlatime.validate.run.validate` (actions, execute, profile, ...),
    then write the report folder (`report.validation`)."""
    v = run.validate(select_pipelines(pipelines), model, preset, **settings)
    write_validation(v)
    return v


def validate_fleet(pipelines: str, robots, batching="fifo,continuous", network=None, **settings):
    """`vlatime validate --robots`: fleets of `pipelines` (names, not 'all') at each size under
    each batching policy (`vlatime.validate.fleet`), then the report folder (`report.fleet_validation`)."""
    from vlatime.report.fleet_validation import write_fleet_validation
    from vlatime.validate.fleet import validate_fleet as run_fleets

    if str(pipelines).strip() == "all":
        raise VlatimeError("--robots runs fleets of named pipelines: give --pipeline NAME[,NAME...], not 'all'")
    v = run_fleets(select_pipelines(pipelines), robots, batching, network, **settings)
    write_fleet_validation(v)
    return v
