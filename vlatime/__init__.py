"""vlatime: how fast and how fluently a VLA policy runs, before you deploy it.

The public API, loaded on first use so that `import vlatime` (and the CLI's
start-up) pays for none of it:

- `simulate`, `simulate_all`, `SimResult`: simulate pipelines on a profile;
- `load_profile`, `Profile`: read and validate a profile;
- `sweep`: many simulations across parameters and stage speeds;
- `fleet`: many robots on one policy server, with batching, and the capacity;
- `build_report`: a report folder of tables and charts;
- `validate`: real closed-loop runs against the simulator;
- `PIPELINES`, `VlatimeError`.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_API = {
    "simulate": "vlatime.simulate.run",
    "simulate_all": "vlatime.simulate.run",
    "SimResult": "vlatime.simulate.run",
    "load_profile": "vlatime.profile.schema",
    "Profile": "vlatime.profile.schema",
    "sweep": "vlatime.sweep.one_axis",
    "fleet": "vlatime.fleet.study",
    "build_report": "vlatime.report.build",
    "validate": "vlatime.commands.validate",
    "PIPELINES": "vlatime.simulate.pipelines",
    "VlatimeError": "vlatime.errors",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'vlatime' has no attribute {name!r}")
