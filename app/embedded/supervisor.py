"""Supervised child processes: each in its own process group, restarted with backoff when it
exits, stopped without orphans; and one-shot `drivebench` steps run to completion.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from app.core.errors import UserError
from app.embedded.config import EmbeddedConfig, drivebench_argv

#: Seconds a child gets between SIGTERM and SIGKILL on shutdown.
STOP_GRACE_S = 10.0
#: A child that exits sooner than this after starting counts as a crash loop step.
FAST_EXIT_S = 10.0
#: After this many consecutive fast exits of the API, serve gives up (port taken, broken config).
MAX_FAST_API_EXITS = 3
#: Restart backoff: min(RESTART_CAP_S, RESTART_BASE_S * 2**consecutive_fast_exits) seconds.
RESTART_BASE_S = 1.0
RESTART_CAP_S = 30.0


def _die_with_parent() -> None:
    """preexec_fn: ask Linux to SIGTERM this child if the supervisor dies (even by SIGKILL)."""
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


@dataclass
class Child:
    """One supervised process and its restart bookkeeping."""

    name: str
    argv: list[str]
    log_path: Path
    process: subprocess.Popen[bytes] | None = None
    started_at: float = 0.0
    fast_exits: int = 0
    restarts: int = 0
    next_start_at: float = 0.0

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None


class Supervisor:
    """Starts children in their own process groups, restarts the ones that exit, stops them all."""

    def __init__(self, env: Mapping[str, str], out: Callable[[str], None]) -> None:
        self.env = dict(env)
        self.out = out
        self.children: list[Child] = []

    def add(self, name: str, argv: list[str], log_path: Path) -> Child:
        child = Child(name=name, argv=argv, log_path=log_path)
        self.children.append(child)
        self._start(child)
        return child

    def _start(self, child: Child) -> None:
        child.log_path.parent.mkdir(parents=True, exist_ok=True)
        with child.log_path.open("ab") as log:
            child.process = subprocess.Popen(
                child.argv,
                env=self.env,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                # Own process group: a terminal's Ctrl-C reaches only the supervisor, which then
                # stops children in order; killpg reaches the pool processes of a Celery worker too.
                start_new_session=True,
                preexec_fn=_die_with_parent,
            )
        child.started_at = time.monotonic()
        self.out(f"started {child.name} (pid {child.process.pid}, log {child.log_path})")

    def poll(self, now: float | None = None) -> list[Child]:
        """Restart children that exited (with backoff); returns the children that exited this call."""
        now = time.monotonic() if now is None else now
        exited: list[Child] = []
        for child in self.children:
            if child.process is None:
                if now >= child.next_start_at:
                    child.restarts += 1
                    self._start(child)
                continue
            code = child.process.poll()
            if code is None:
                continue
            exited.append(child)
            _kill_group(child.process.pid, signal.SIGKILL)  # its pool processes, if any survived it
            ran_s = now - child.started_at
            child.fast_exits = child.fast_exits + 1 if ran_s < FAST_EXIT_S else 0
            delay = min(RESTART_CAP_S, RESTART_BASE_S * 2.0 ** max(0, child.fast_exits - 1))
            self.out(
                f"{child.name} (pid {child.process.pid}) exited with code {code}; restarting in {delay:g} s"
            )
            child.process = None
            child.next_start_at = now + delay
        return exited

    def stop(self, grace_s: float = STOP_GRACE_S) -> None:
        """SIGTERM every child's group, wait up to `grace_s`, then SIGKILL what is left."""
        live = [c.process for c in self.children if c.process is not None and c.process.poll() is None]
        for process in live:
            _kill_group(process.pid, signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for process in live:
            remaining = max(0.0, deadline - time.monotonic())
            try:
                process.wait(timeout=remaining)
            except subprocess.TimeoutExpired:
                self.out(f"pid {process.pid} did not stop within {grace_s:g} s; killing it")
        for process in live:
            # Whatever is left of the group (a pool process that outlived its worker, a leader that
            # ignored SIGTERM). Only groups of children started here, whose leader was just waited
            # for: exited children's groups were killed when poll() saw them exit.
            _kill_group(process.pid, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                process.wait(timeout=5)


def _kill_group(pgid: int, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, sig)


def run_step(
    config: EmbeddedConfig,
    env: Mapping[str, str],
    args: Sequence[str],
    *,
    log: Path,
    timeout_s: float = 600.0,
) -> str:
    """Run one `drivebench` command to completion; its stdout is returned, everything is logged."""
    argv = drivebench_argv(config, *args)
    log.parent.mkdir(parents=True, exist_ok=True)
    process = subprocess.Popen(
        argv,
        env=dict(env),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=_die_with_parent,
    )
    try:
        stdout_b, stderr_b = process.communicate(timeout=timeout_s)
    except BaseException:
        # Ctrl-C or timeout while a step runs: never leave it behind.
        _kill_group(process.pid, signal.SIGKILL)
        process.wait()
        raise
    stdout, stderr = stdout_b.decode(errors="replace"), stderr_b.decode(errors="replace")
    with log.open("a", encoding="utf-8") as handle:
        handle.write(f"$ drivebench {' '.join(args)}\n{stdout}{stderr}")
    if process.returncode != 0:
        last = (stderr.strip() or stdout.strip() or "no output").splitlines()[-1]
        raise UserError(
            f"`drivebench {' '.join(args)}` failed (exit {process.returncode}): {last}; see {log}"
        )
    return stdout
