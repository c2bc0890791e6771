"""Shared by the MAVLink tests that fly `smqt fly` against `smqt sitl`: the binary, starting the
SITL and reading its port lines, the flight file, stopping a process.

`smqt sitl --base-port 0` prints one line per endpoint, then `ready`:

    vehicle 0  sysid 1 comp 1 udp 127.0.0.1:40121
    vehicle 1  sysid 2 comp 1 udp 127.0.0.1:40122
    mocap      sysid 200 comp 197 udp 127.0.0.1:40123
    ready

`prefix` runs a command inside something else, e.g. `["ip", "netns", "exec", NS]`.
"""

from __future__ import annotations

import re
import subprocess
import threading
import time
from pathlib import Path

import pytest

from conftest import smqt_bin  # noqa: F401  (re-exported: the MAVLink tests import it from here)

ROOT = Path(__file__).resolve().parents[2]
SITL_LINE = re.compile(r"^(vehicle \d+|mocap)\s+sysid (\d+)\s+comp (\d+)\s+udp ([\d.]+):(\d+)(?: tcp ([\d.]+):(\d+))?")


class StderrLines(threading.Thread):
    """Reads a process's stderr line by line, with the time each arrived (monotonic), so that
    the pipe never fills (a full pipe would block the process's next note)."""

    def __init__(self, proc: subprocess.Popen):
        super().__init__(daemon=True)
        self.proc = proc
        self.lines: list[tuple[float, str]] = []

    def run(self):
        for line in self.proc.stderr:
            self.lines.append((time.monotonic(), line.rstrip("\n")))

    def first(self, pattern: str) -> float | None:
        """When the first line matching `pattern` arrived."""
        r = re.compile(pattern)
        return next((t for t, l in list(self.lines) if r.search(l)), None)

    def text(self) -> str:
        return "\n".join(l for _, l in list(self.lines))


def start_sitl(*args: str, prefix: list[str] | None = None, scenario: str = "s2qt-rectangle",
               scenario_file: str | None = None, duration: float = 120.0, wait_s: float = 60.0):
    """`smqt sitl --builtin SCENARIO (or SCENARIO_FILE) --base-port 0 --duration D ARGS…`;
    returns (process, {"vehicle 0": (sysid, port), …, "mocap": (sysid, port)}) once it printed
    `ready`; with `--tcp-base-port`, `process.tcp_ports` has each endpoint's TCP port."""
    source = [str(scenario_file)] if scenario_file else ["--builtin", scenario]
    cmd = list(prefix or []) + [smqt_bin(), "sitl", *source, "--base-port", "0",
                                "--duration", str(duration), *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ports: dict[str, tuple[int, int]] = {}
    tcp_ports: dict[str, int] = {}
    deadline = time.monotonic() + wait_s
    ready = False
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        m = SITL_LINE.match(line.strip())
        if m:
            ports[m[1]] = (int(m[2]), int(m[5]))
            if m[7]:
                tcp_ports[m[1]] = int(m[7])
        if line.strip() == "ready":
            ready = True
            break
    proc.tcp_ports = tcp_ports
    proc.stderr_lines = StderrLines(proc)
    proc.stderr_lines.start()
    if not ready or "mocap" not in ports:
        _, err = stop(proc)
        pytest.fail(f"smqt sitl did not start: {ports} {err[-2000:]}")
    return proc, ports


def stop(proc: subprocess.Popen, timeout: float = 10.0) -> tuple[str, str]:
    """SIGTERM, then SIGKILL after `timeout`; returns (the rest of stdout, all of stderr when a
    `StderrLines` reads it, else the rest of it)."""
    if proc.poll() is None:
        proc.terminate()
    reader = getattr(proc, "stderr_lines", None)
    try:
        if reader is not None:
            proc.wait(timeout=timeout)
            out = proc.stdout.read() if proc.stdout else ""
            reader.join(timeout=timeout)
            return out, reader.text()
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=timeout)
        if reader is not None:
            reader.join(timeout=timeout)
            return "", reader.text()
        return proc.communicate(timeout=timeout)
    except ValueError:  # streams already read
        return "", reader.text() if reader is not None else ""


def flight_toml(ports: dict, *, rate_hz: float = 200.0, ramp_s: float = 2.0, mission_s: float = 10.0,
                vehicle_ports: dict | None = None, extra_flight: str = "", extra_safety: str = "",
                scenario: str = "s2qt-rectangle", scenario_file: str | None = None) -> str:
    """A flight file for the SITL's `ports` (a vehicle's port replaced by `vehicle_ports[k]`,
    e.g. a relay's); the built-in `scenario`, or `scenario_file`."""
    source = f'file = "{scenario_file}"' if scenario_file else f'builtin = "{scenario}"'
    text = f"""
[flight]
rate_hz = {rate_hz}
ramp_s = {ramp_s}
mission_s = {mission_s}
{extra_flight}
[scenario]
{source}
[mocap]
url = "udp://127.0.0.1:{ports['mocap'][1]}"
system_id = {ports['mocap'][0]}
[safety]
max_tip_error = 0.3
max_tilt_deg = 45
geofence_min = [-10, -10, -10]
geofence_max = [10, 10, 5]
{extra_safety}
"""
    k = 0
    while f"vehicle {k}" in ports:
        sysid, port = ports[f"vehicle {k}"]
        port = (vehicle_ports or {}).get(k, port)
        text += f"""
[[vehicles]]
system_id = {sysid}
url = "udp://127.0.0.1:{port}"
thrust_curve = {{ kind = "scenario" }}
"""
        k += 1
    return text
