"""Wall time and peak memory of one command run as a subprocess, with a memory guard.

Peak RSS is measured two ways: `/usr/bin/time -v` ("Maximum resident set size": the largest single
process of the command, exact, from the kernel's rusage) and a 0.1 s poll of /proc summing the RSS
of the whole process tree (worker pools included; a poll can miss a peak shorter than 0.1 s). The
poll also stops a command whose tree exceeds `mem_cap_bytes`, so a benchmark cannot push a shared
machine into swapping or the OOM killer; such a result says `killed: memory cap`.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

TIME_BIN = "/usr/bin/time"
POLL_S = 0.1


@dataclass(frozen=True)
class Measurement:
    """One command's outcome: wall seconds, peak RSS of the largest process and of the tree, status."""

    command: str
    rc: int
    wall_s: float
    max_rss_bytes: int  # largest single process (/usr/bin/time -v); 0 where unknown
    tree_rss_bytes: int  # largest polled sum over the process tree
    status: str  # "ok", "failed (rc N)", "killed: timeout", "killed: memory cap"
    stdout_tail: str

    def as_dict(self) -> dict:
        """JSON-ready fields."""
        return asdict(self)


def repo_env(repo: Path) -> dict[str, str]:
    """The environment with `repo` first on PYTHONPATH, so subprocesses import this checkout's packages."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(repo), env.get("PYTHONPATH", "")) if p)
    return env


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(p) for p in text.split()]


def _rss_bytes(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def tree_rss_bytes(pid: int) -> int:
    """Sum of VmRSS over `pid` and all its descendants (0 for a process that is gone)."""
    total, stack = 0, [pid]
    while stack:
        p = stack.pop()
        total += _rss_bytes(p)
        stack.extend(_children(p))
    return total


def _max_rss(time_report: str) -> int:
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", time_report)
    return int(m.group(1)) * 1024 if m else 0


def measure(
    argv: Sequence[str],
    *,
    cwd: Path | None = None,
    env: dict[str, str] | None = None,
    timeout_s: float = 1800.0,
    mem_cap_bytes: int = 12 * 2**30,
    log_path: Path | None = None,
) -> Measurement:
    """Run `argv` under /usr/bin/time -v; stdout and stderr go to `log_path` (or a temporary file)."""
    with tempfile.NamedTemporaryFile("w+", suffix=".time", delete=False) as report:
        report_path = Path(report.name)
    log = open(log_path, "w") if log_path else tempfile.TemporaryFile("w+")
    start = time.perf_counter()
    proc = subprocess.Popen(
        [TIME_BIN, "-v", "-o", str(report_path), *argv],
        cwd=cwd,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,  # so a guard can stop the whole group, and only it
    )
    peak, status = 0, ""
    try:
        while proc.poll() is None:
            peak = max(peak, tree_rss_bytes(proc.pid))
            elapsed = time.perf_counter() - start
            if elapsed > timeout_s:
                status = "killed: timeout"
            elif peak > mem_cap_bytes:
                status = "killed: memory cap"
            if status:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                break
            time.sleep(POLL_S)
    except BaseException:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        raise
    wall = time.perf_counter() - start
    rc = proc.returncode
    log.flush()
    if log_path is None:
        log.seek(0)
        tail = log.read()[-2000:]
    else:
        tail = Path(log_path).read_text(errors="replace")[-2000:]
    log.close()
    text = report_path.read_text() if report_path.exists() else ""
    report_path.unlink(missing_ok=True)
    m = re.search(r"Command exited with non-zero status (\d+)", text)
    if m:
        rc = int(m.group(1))
    if not status:
        status = "ok" if rc == 0 else f"failed (rc {rc})"
    return Measurement(" ".join(argv), rc, wall, _max_rss(text), peak, status, tail)
