"""Sub-commands of `drivebench`, one module per command group (see `app.cli`)."""

from __future__ import annotations

from types import ModuleType

from app.commands import dataset, evaluate, placerec, server, service

COMMAND_MODULES: tuple[ModuleType, ...] = (evaluate, server, dataset, placerec, service)
