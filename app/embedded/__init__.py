"""The embedded default: `drivebench serve` runs the whole service on one machine, supervised.

Everything lives under the data directory (default `./drivebench-data`):

```
drivebench.db          SQLite database (all state, all files: DESIGN.md §2)
broker/                kombu filesystem transport: queue/, control/, processed/
benchmark/             the generated demo benchmark (first start only)
logs/<child>.log       output of each supervised process
secret_key             the signing key, created once (mode 0600)
state.json             which first-start steps are done (so a restart never redoes them)
serve.lock             held while a supervisor runs on this directory
```

The supervisor starts real processes, exactly as production runs them, only with SQLite and the
filesystem transport: the API (uvicorn), N Celery workers (prefork, one pool process each, so the
time limits apply) and the sweeper loop. A child that exits is restarted with backoff. SIGINT or
SIGTERM stops them all: SIGTERM to each child's process group, then SIGKILL to whatever is left
after the grace period, so no orphan survives (Celery's pool processes are in their worker's group).

First start (nothing in `state.json` yet): migrations, `dataset generate --preset demo`, `dataset
load`, an admin account with a random password and an API token (printed once), then, once the API
answers, the generated baselines are submitted through the REST API like any user's submission.
This module never imports `worker/`: it starts processes by command line.
"""

from app.embedded.baselines import Baseline, BaselinePublisher, find_baselines
from app.embedded.config import DEFAULT_DATA_DIR, EmbeddedConfig, child_environment, secret_key
from app.embedded.first_start import State, first_start, mark_restored
from app.embedded.serve import prune_processed, serve
from app.embedded.supervisor import Child, Supervisor, run_step

__all__ = [
    "DEFAULT_DATA_DIR",
    "Baseline",
    "BaselinePublisher",
    "Child",
    "EmbeddedConfig",
    "State",
    "Supervisor",
    "child_environment",
    "find_baselines",
    "first_start",
    "mark_restored",
    "prune_processed",
    "run_step",
    "secret_key",
    "serve",
]
