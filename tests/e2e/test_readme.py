"""Every command block of the README's "Evaluate a trajectory locally" and "Running the service"
sections runs, as a reader would run it, and succeeds (issue 11).

The blocks are read from README.md (```sh fences; ```text fences are synopses), so an edit that
breaks a command fails here. They run in bash with `set -e -o pipefail`, in a fresh directory
holding a copy of `examples/`, with the project's `drivebench` first on PATH and none of the
service's variables set. Long-running servers are started in the background and checked to come
up: `drivebench serve` (on a free port, which `DRIVEBENCH_SERVER` then names, as the README's
default address may be taken on a test machine), and in the production block `drivebench api`,
`worker` and `sweeper`. The production block's placeholders are replaced by what a reader would
put there: a fresh PostgreSQL database, a private Redis database, a benchmark folder, a password
and a secret key.
"""

from __future__ import annotations

import os
import re
import secrets
import shlex
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from tests.e2e.procs import ROOT, free_port
from tests.e2e.test_cli_lifecycle import wait_idle
from tests.e2e.test_embedded_serve import Serve
from tests.service_helpers import write_tiny_benchmark

pytestmark = [pytest.mark.services, pytest.mark.timeout(900)]

README = ROOT / "README.md"
SECTIONS = ("## Evaluate a trajectory locally", "## Running the service")
LONG_RUNNING = re.compile(r"^drivebench (serve|api|worker|sweeper)\b(?!.*--once)")


class ReadmeServe(Serve):
    """The README's `drivebench serve` line, run by bash in the reader's directory (plus a port)."""

    def __init__(self, command: str, cwd: Path, port: int, env: dict[str, str]) -> None:
        self.port = port
        self.lines: list[str] = []
        self.popen = subprocess.Popen(
            ["bash", "-c", f"exec {command} --port {port}"],
            cwd=cwd,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()


def section(text: str, heading: str) -> str:
    start = text.index(heading + "\n")
    end = text.find("\n## ", start + len(heading))
    return text[start : end if end >= 0 else len(text)]


def sh_blocks(text: str) -> list[str]:
    return re.findall(r"^```sh\n(.*?)^```", text, flags=re.DOTALL | re.MULTILINE)


def commands(block: str) -> list[str]:
    """The block's commands: continuation lines joined, comments and blank lines dropped."""
    joined = re.sub(r"\\\n\s*", " ", block)
    out = []
    for line in joined.splitlines():
        code = re.sub(r"\s+#\s.*$", "", line).strip()  # a trailing comment (`#` after a space)
        if code and not code.startswith("#"):
            out.append(code)
    return out


def readme_blocks() -> list[tuple[str, str]]:
    text = README.read_text(encoding="utf-8")
    return [(heading, block) for heading in SECTIONS for block in sh_blocks(section(text, heading))]


def environment() -> dict[str, str]:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("DATABASE_URL", "BROKER_URL", "DATA_DIR", "DRIVEBENCH_SERVER", "DRIVEBENCH_TOKEN")
    }
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    return env


def bash(script: str, cwd: Path, env: dict[str, str], timeout_s: float = 600) -> None:
    done = subprocess.run(
        ["bash", "-e", "-o", "pipefail", "-x", "-c", script],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )
    assert done.returncode == 0, f"README block failed ({done.returncode}):\n{script}\n{done.stderr[-4000:]}"
    assert "Traceback" not in done.stderr, done.stderr[-4000:]


def test_the_readme_has_the_blocks_this_test_runs() -> None:
    blocks = readme_blocks()
    assert len(blocks) >= 4
    all_commands = [c for _, block in blocks for c in commands(block)]
    assert any(c.startswith("drivebench evaluate-dir") for c in all_commands)
    assert any(c.startswith("drivebench serve") for c in all_commands)
    assert any(c.startswith("drivebench publish") for c in all_commands)


def test_every_readme_command_block_runs(tmp_path: Path, pg_url: str, redis_broker: str) -> None:
    work = tmp_path / "reader"
    work.mkdir()
    shutil.copytree(ROOT / "examples", work / "examples")
    env = environment()
    placeholders = {
        "SECRET_KEY=...": f"SECRET_KEY={secrets.token_urlsafe(48)}",
        "DATABASE_URL=postgresql://drivebench:PW@db:5432/drivebench": f"DATABASE_URL={pg_url}",
        "BROKER_URL=redis://redis:6379/0": f"BROKER_URL={redis_broker}",
        "/srv/benchmark": str(write_tiny_benchmark(tmp_path / "srv-benchmark")),
        "--password '...'": "--password 'a long admin password'",
    }
    serve: Serve | None = None
    ran = 0
    try:
        for _, block in readme_blocks():
            lines = commands(block)
            if len(lines) == 1 and lines[0].startswith("drivebench serve"):
                # `serve` runs until Ctrl-C: start it, wait for its first start, go on in a "second shell"
                serve = ReadmeServe(lines[0], work, free_port(), env)
                serve.line_with("api token:", timeout_s=400)
                wait_idle(serve.url)
                env["DRIVEBENCH_SERVER"] = serve.url
                ran += 1
                continue
            # background servers are stopped however the block ends
            script: list[str] = [
                "pids=()",
                """trap '[ ${#pids[@]} -eq 0 ] || kill "${pids[@]}" 2>/dev/null || true' EXIT""",
            ]
            for line in lines:
                for placeholder, value in placeholders.items():
                    line = line.replace(placeholder, value)
                if LONG_RUNNING.match(line):
                    name = line.split()[1]
                    port = free_port()
                    extra = f" --port {port}" if name == "api" else ""
                    script.append(f"{line}{extra} > {name}.log 2>&1 & pids+=($!)")
                    if name == "api":
                        script.append(f"{sys.executable} -c {shlex.quote(wait_for_health(port))}")
                    else:
                        script.append(f"sleep 3; kill -0 $! || (cat {name}.log; exit 1)")
                else:
                    script.append(line)
                ran += 1
            bash("\n".join(script), work, env)
    finally:
        if serve is not None:
            serve.kill()
    assert ran >= 20  # every command of both sections, not a few
    assert (work / "fig.png").read_bytes()[:4] == b"\x89PNG"


def wait_for_health(port: int) -> str:
    return (
        "import time, httpx\n"
        "for _ in range(240):\n"
        "    try:\n"
        f"        response = httpx.get('http://127.0.0.1:{port}/api/v1/health', timeout=5)\n"
        "        if response.status_code == 200: break\n"
        "    except httpx.TransportError: pass\n"
        "    time.sleep(0.5)\n"
        "else: raise SystemExit('drivebench api did not answer')\n"
    )
