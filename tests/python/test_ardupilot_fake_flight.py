"""Issue #25 item 4's closed loop: `smqt sitl --physics ardupilot-json --ardupilot-bin FAKE` runs
one fake ArduCopter autopilot per quadrotor (crates/smqt-mavlink/tests/fake_arducopter_autopilot.py:
JSON servo packets in lock-step, an attitude controller on PWM through ArduCopter's quad-X mixer
and motor curve, ArduCopter's MAVLink rules for GUIDED_NOGPS, LAND and the land detector; written
from the interfaces, not ArduPilot code) and `smqt fly` (`autopilot = "ardupilot"`) flies the
Fig. 5 rectangle on them, once over `tcp://` (each fake's TCP server, SITL's SERIAL0) and once
over `udpin://` (each fake sends to the ground's port). Each flight must end `done` with every
vehicle disarmed, its measured mission tip RMS within a multiple of the in-process run's (see
`TIP_RMS_FACTOR`). Prints the tip RMS, setpoint rate, late ticks and the lock-step's real-time
factor (docs/ARDUPILOT_SITL.md, "Closed loop with fake autopilots in CI").

Loopback only, free ports only (physics and mocap: the server's printed ports; the fakes' TCP
servers: port 0, read back from their `mavlink.txt`; the ground's UDP ports: probed free), every
wait bounded, the SITL (and with it the fakes, which the launcher kills) stopped on every path.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sitl_fleet import ROOT, StderrLines, flight_toml, smqt_bin, stop
from test_mavlink_links import free_udp_base

FAKE = ROOT / "crates" / "smqt-mavlink" / "tests" / "fake_arducopter_autopilot.py"
# the s2qt-ideal preset's quadrotor (smqt-core model/presets.rs `hummingbird`): inertia (kg m^2),
# arm (m), drag torque per thrust k_m / k_f (m), one rotor's largest thrust (N)
HUMMINGBIRD = dict(FAKE_IXX=3.6e-3, FAKE_IYY=3.6e-3, FAKE_IZZ=7.2e-3, FAKE_ARM=0.17,
                   FAKE_YAW_PER_THRUST=0.016, FAKE_ROTOR_TMAX=5.0)
# the flight: the whole Fig. 5 rectangle (period 20 s) after a 2-s ramp, back in 2 s
FLIGHT = dict(rate_hz=200.0, ramp_s=2.0, mission_s=20.0)
# measured / in-process measured tip RMS allowed (see the assertion's comment)
TIP_RMS_FACTOR = 3.0
# the largest lag of the physics clock behind the wall clock (s) under which that bound applies,
# and the bound beyond it (m; see the assertion's comment)
MAX_LAG_S = 0.1
LAGGED_TIP_RMS = 0.1
PHYSICS_LINE = re.compile(r"^physics (\d+)\s+sysid (\d+)\s+udp ([\d.]+):(\d+)")
MOCAP_LINE = re.compile(r"^mocap\s+sysid (\d+)\s+comp (\d+)\s+udp ([\d.]+):(\d+)")


def in_process_rectangle() -> dict:
    """`smqt run` of the built-in rectangle (no MAVLink): the reference the flights are bounded by."""
    r = subprocess.run([smqt_bin(), "run", "--builtin", "s2qt-rectangle", "--no-log", "--json", "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout[: r.stdout.index("\n}") + 2])


@pytest.fixture(scope="module")
def reference() -> dict:
    return in_process_rectangle()


class FakeFleet:
    """`smqt sitl --physics ardupilot-json` launching the fake autopilots; stopped by `close()`
    (SIGTERM to smqt, which kills its instances; any instance still alive is then killed by its pid)."""

    def __init__(self, tmp_path: Path, gcs_udp_base: int = 0):
        self.dir = tmp_path / "ardupilot"
        wrapper = tmp_path / "fake-arducopter"
        # the launcher runs a binary: this venv's Python on the fake (pymavlink)
        wrapper.write_text(f"#!/bin/sh\nexec {sys.executable} {FAKE} \"$@\"\n")
        wrapper.chmod(0o755)
        parm = tmp_path / "fake.parm"
        values = dict(HUMMINGBIRD, FAKE_TCP_PORT=0, FAKE_GCS_UDP=gcs_udp_base)
        parm.write_text("".join(f"{k} {v}\n" for k, v in values.items()))
        cmd = [smqt_bin(), "sitl", "--builtin", "s2qt-rectangle", "--physics", "ardupilot-json",
               "--physics-port", "0", "--base-port", "0", "--ardupilot-bin", str(wrapper), "--defaults",
               str(parm), "--ardupilot-dir", str(self.dir), "--duration", "120", "--idle-timeout", "10"]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.physics: dict[int, int] = {}  # instance -> sysid
        self.mocap = None
        deadline = time.monotonic() + 60
        ready = False
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            if m := PHYSICS_LINE.match(line.strip()):
                self.physics[int(m[1])] = int(m[2])
            if m := MOCAP_LINE.match(line.strip()):
                self.mocap = (int(m[1]), int(m[4]))
            if line.strip() == "ready":
                ready = True
                break
        self.proc.stderr_lines = StderrLines(self.proc)
        self.proc.stderr_lines.start()
        if not ready or self.mocap is None or not self.physics:
            _, err = self.close()
            pytest.fail(f"smqt sitl --physics ardupilot-json did not start: {err[-2000:]}")
        # each fake writes its MAVLink ports once bound
        self.tcp: dict[int, int] = {}
        self.udp: dict[int, int] = {}
        deadline = time.monotonic() + 30
        while len(self.tcp) < len(self.physics) and time.monotonic() < deadline:
            for i in self.physics:
                f = self.dir / f"instance-{i}" / "mavlink.txt"
                if i not in self.tcp and f.exists():
                    for line in f.read_text().splitlines():
                        kind, addr = line.split()[:2]
                        port = int(addr.rsplit(":", 1)[1])
                        (self.tcp if kind == "tcp" else self.udp)[i] = port
            time.sleep(0.05)
        if len(self.tcp) < len(self.physics):
            _, err = self.close()
            pytest.fail(f"the fake autopilots did not write their ports: {err[-2000:]}")

    def ports(self, vehicle_port) -> dict:
        """sitl_fleet's port map: vehicle k -> (sysid, vehicle_port(k)), the mocap."""
        out = {f"vehicle {i}": (sysid, vehicle_port(i)) for i, sysid in self.physics.items()}
        out["mocap"] = self.mocap
        return out

    def stats(self) -> list[dict]:
        out = []
        for i in sorted(self.physics):
            f = self.dir / f"instance-{i}" / "stats.json"
            out.append(json.loads(f.read_text()) if f.exists() else {})
        return out

    def close(self) -> tuple[str, str]:
        out, err = stop(self.proc, timeout=15)
        for i in self.physics:
            pid_file = self.dir / f"instance-{i}" / "pid.txt"
            if pid_file.exists():
                try:
                    os.kill(int(pid_file.read_text()), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
        return out, err


@pytest.fixture
def fleet_factory(tmp_path):
    made = []

    def make(**kw) -> FakeFleet:
        f = FakeFleet(tmp_path, **kw)
        made.append(f)
        return f

    yield make
    for f in made:
        f.close()


def fly(tmp_path: Path, text: str) -> dict:
    text = text.replace('thrust_curve = { kind = "scenario" }',
                        'autopilot = "ardupilot"\nthrust_curve = { kind = "scenario" }')
    f = tmp_path / "flight.toml"
    f.write_text(text)
    p = subprocess.run([smqt_bin(), "fly", str(f), "--no-log", "--json"], capture_output=True, text=True,
                       timeout=90)
    assert p.stdout, p.stderr[-3000:]
    report = json.loads(p.stdout)
    assert p.returncode == 0 and report["outcome"] == "done", (report.get("abort_reason"), p.stderr[-3000:])
    return report


def check_and_print(name: str, report: dict, fleet: FakeFleet, reference: dict):
    _, err = fleet.close()
    stats = fleet.stats()
    rtf = re.findall(r"real-time factor ([\d.]+)", err)
    rms = report["mission_tip_rms"]
    ref = reference["tip_error_measured_rms"]
    print(f"\n{name}: outcome {report['outcome']}, mission tip RMS {rms * 1e3:.2f} mm (measured), max "
          f"{report['mission_tip_max'] * 1e3:.2f} mm, setpoints {report['rate_hz']:.1f} Hz, late ticks "
          f"{report['late_ticks']}; in-process measured tip RMS {ref * 1e3:.2f} mm; lock-step real-time factor "
          f"{rtf[-1] if rtf else '?'}; per fake: setpoints "
          f"{[s.get('setpoints') for s in stats]}, frames {[s.get('frames') for s in stats]}, resends "
          f"{[s.get('resends') for s in stats]}, late frames {[s.get('late_frames') for s in stats]}, behind the wall clock at most "
          f"{[round(s.get('lag_max_s', 0), 3) for s in stats]} s, at the end {[round(s.get('lag_s', 0), 3) for s in stats]} s, "
          f"motor saturations {[s.get('saturated') for s in stats]}, attitude "
          f"error RMS {[round(s['att_err_rms_deg'], 3) if s.get('att_err_rms_deg') else None for s in stats]} deg, "
          f"max {[round(s.get('att_err_max_deg', 0), 2) for s in stats]} deg")
    # every vehicle disarmed, and no setpoint dropped for arriving outside GUIDED_NOGPS
    for s in stats:
        notes = [n for n in s["notes"] if "armed" in n]
        assert notes and notes[-1].endswith("disarmed"), s["notes"]
        assert s["dropped_setpoints"] == 0, s
    # The bound: the in-process run (same plant, smqt's own attitude loop at 500 Hz, the mocap's
    # 5 ms latency) is the reference; the flight adds the fakes' attitude loop (the same gains at
    # 250 Hz through PWM quantised to 1 us and the quad-X mixer), the link's delay and jitter and
    # the ground's 200-Hz wall-clock ticks; TIP_RMS_FACTOR x the reference still tells a tracking
    # flight from one that loses the tip (the flight's abort bound is 0.3 m).
    # The ground flies on the wall clock, the plant on the lock-step's physics clock: the bound
    # holds only while the lock-step keeps real time. When the machine stalls the N + 2 processes
    # of a round (measured on a 2-core machine at load 13: the physics fell 0.6 s behind with the
    # plant on its stand and no ground, 3-4 s in flight, then raced to catch up), the tool is
    # flown on a clock that is not the reference's: then only "it still tracks" is asserted (RMS
    # under LAGGED_TIP_RMS, a third of the abort bound) and the lag is printed.
    lag = max(s.get("lag_max_s", 0.0) for s in stats)
    if lag <= MAX_LAG_S:
        assert rms <= TIP_RMS_FACTOR * ref, (rms, ref, lag)
    else:
        print(f"{name}: the lock-step fell {lag:.2f} s behind the wall clock (an overloaded machine): "
              f"tip RMS bounded by {LAGGED_TIP_RMS * 1e3:.0f} mm, not {TIP_RMS_FACTOR} x the reference")
        assert rms <= LAGGED_TIP_RMS, (rms, lag)
    assert rtf, err[-2000:]
    return rms


def test_fake_arducopters_fly_the_rectangle_over_tcp(tmp_path, fleet_factory, reference):
    fleet = fleet_factory()
    ports = fleet.ports(lambda i: fleet.tcp[i])
    text = flight_toml(ports, **FLIGHT)
    for i, port in fleet.tcp.items():
        text = text.replace(f"udp://127.0.0.1:{port}\"", f"tcp://127.0.0.1:{port}\"")
    assert text.count("tcp://") == len(fleet.tcp)
    report = fly(tmp_path, text)
    check_and_print("tcp", report, fleet, reference)


def test_fake_arducopters_fly_the_rectangle_over_udpin(tmp_path, fleet_factory, reference):
    base = free_udp_base(2)
    fleet = fleet_factory(gcs_udp_base=base)
    ports = fleet.ports(lambda i: base + i)
    text = flight_toml(ports, **FLIGHT)
    for i in fleet.physics:
        text = text.replace(f"udp://127.0.0.1:{base + i}\"", f"udpin://127.0.0.1:{base + i}\"")
    assert text.count("udpin://") == len(fleet.physics)
    report = fly(tmp_path, text)
    check_and_print("udpin", report, fleet, reference)
