"""`smqt sitl` against real MAVLink peers: MAVSDK (the `mavsdk` package, which embeds the MAVSDK
C++ library) as a ground station on vehicle 0, and a pymavlink ground on vehicle 1.

MAVSDK connects, sees the vehicle (heartbeat, attitude telemetry, flight mode), arms it, starts
`Offboard` with `set_attitude` and drives it: the vehicle's thrust axis follows a 5-degree roll
step. The second quadrotor of the S2QT is held in hover by pymavlink meanwhile (the SITL releases
the tool only when every vehicle is armed in offboard).

The CLI is `$SMQT_BIN` (or the newest target*/{release,debug}/smqt). Everything is on loopback,
on free ports; every wait is bounded.
"""

from __future__ import annotations

import math
import os
import re
import socket
import subprocess
import threading
import time

import pytest

from sitl_fleet import smqt_bin

os.environ.setdefault("MAVLINK20", "1")  # pymavlink: MAVLink 2 framing, as the SITL speaks
mavsdk = pytest.importorskip("mavsdk")
mavutil = pytest.importorskip("pymavlink.mavutil")

def free_base_port(count: int) -> int:
    """A base port with `count` consecutive free UDP ports on loopback (bounded search)."""
    for _ in range(200):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        base = s.getsockname()[1]
        s.close()
        if base + count > 65535:
            continue
        socks = []
        try:
            for k in range(count):
                t = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(t)
                t.bind(("127.0.0.1", base + k))
            return base
        except OSError:
            continue
        finally:
            for t in socks:
                t.close()
    pytest.skip("no free consecutive UDP ports")


def start_sitl(base: int, duration: float):
    proc = subprocess.Popen(
        [smqt_bin(), "sitl", "--builtin", "s2qt-rectangle", "--base-port", str(base),
         "--duration", str(duration)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    lines = []
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.strip())
        if line.strip() == "ready":
            break
    if "ready" not in lines:
        proc.kill()
        out, err = proc.communicate(timeout=10)
        pytest.fail(f"smqt sitl did not start: {lines} {err}")
    hover = {}
    for l in lines:
        m = re.match(r"hover vehicle (\d+) thrust_n (\S+) throttle (\S+)", l)
        if m:
            hover[int(m.group(1))] = float(m.group(3))
    return proc, lines, hover


def thrust_axis(roll_deg: float, pitch_deg: float, yaw_deg: float):
    """Body z (FRD) in NED of Z-Y-X Euler angles: R e3."""
    r, p, y = (math.radians(a) for a in (roll_deg, pitch_deg, yaw_deg))
    return (
        math.cos(y) * math.sin(p) * math.cos(r) + math.sin(y) * math.sin(r),
        math.sin(y) * math.sin(p) * math.cos(r) - math.cos(y) * math.sin(r),
        math.cos(p) * math.cos(r),
    )


def angle_deg(a, b) -> float:
    dot = sum(x * y for x, y in zip(a, b))
    return math.degrees(math.acos(max(-1.0, min(1.0, dot))))


class HoldVehicle(threading.Thread):
    """pymavlink ground for one vehicle: arm, stream its attitude at hover throttle (50 Hz),
    offboard after 1.3 s; until stopped (at most `limit` s)."""

    def __init__(self, port: int, sysid: int, throttle: float, limit: float = 30.0):
        super().__init__(daemon=True)
        self.port, self.sysid, self.throttle, self.limit = port, sysid, throttle, limit
        self.stop = threading.Event()
        self.acks = []
        self.error = None

    def run(self):
        try:
            m = mavutil.mavlink_connection(
                f"udpout:127.0.0.1:{self.port}", source_system=254, dialect="common"
            )
            m.mav.heartbeat_send(6, 8, 0, 0, 0)
            q = None
            deadline = time.monotonic() + 10
            while q is None and time.monotonic() < deadline:
                msg = m.recv_match(type="ATTITUDE_QUATERNION", blocking=True, timeout=0.5)
                if msg is None:
                    m.mav.heartbeat_send(6, 8, 0, 0, 0)
                    continue
                q = [msg.q1, msg.q2, msg.q3, msg.q4]
            if q is None:
                raise RuntimeError("no ATTITUDE_QUATERNION from the vehicle")
            m.mav.command_long_send(self.sysid, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
            start = time.monotonic()
            sent_mode = False
            while not self.stop.is_set() and time.monotonic() - start < self.limit:
                m.mav.set_attitude_target_send(0, self.sysid, 1, 0b0000_0111, q, 0, 0, 0,
                                               self.throttle)
                if not sent_mode and time.monotonic() - start > 1.3:
                    m.mav.command_long_send(self.sysid, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0)
                    sent_mode = True
                while True:
                    a = m.recv_match(type="COMMAND_ACK", blocking=False)
                    if a is None:
                        break
                    self.acks.append((a.command, a.result))
                time.sleep(0.02)
        except Exception as e:  # reported by the test
            self.error = e


def test_mavsdk_connects_arms_and_drives_a_sitl_vehicle():
    base = free_base_port(3)
    proc, lines, hover = start_sitl(base, duration=60)
    hold = None
    drone = None
    sdk = None
    try:
        assert lines[0].startswith("vehicle 0") and f"127.0.0.1:{base}" in lines[0], lines
        assert set(hover) == {0, 1}, lines
        hold = HoldVehicle(base + 1, 2, hover[1])
        hold.start()

        from mavsdk import ComponentType, Configuration, Mavsdk
        from mavsdk.plugins.action import Action
        from mavsdk.plugins.offboard import Attitude, Offboard
        from mavsdk.plugins.telemetry import FlightMode, Telemetry

        sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        sdk.add_any_connection(f"udpout://127.0.0.1:{base}")
        drone = sdk.first_autopilot(10.0)
        assert drone is not None, "MAVSDK saw no autopilot"
        telemetry = Telemetry(drone)
        action = Action(drone)
        offboard = Offboard(drone)

        # sees it: attitude telemetry, disarmed, a PX4 flight mode
        # (MAVSDK's telemetry reads NaN until the first ATTITUDE_QUATERNION has arrived)
        att = None
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            try:
                a = telemetry.attitude_euler()
                if all(math.isfinite(x) for x in (a.roll_deg, a.pitch_deg, a.yaw_deg)):
                    att = a
                    break
            except Exception:
                pass
            time.sleep(0.1)
        assert att is not None, "no finite attitude from the vehicle"
        assert telemetry.armed() is False
        roll0, pitch0, yaw0 = att.roll_deg, att.pitch_deg, att.yaw_deg

        action.arm()
        deadline = time.monotonic() + 5
        while not telemetry.armed() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert telemetry.armed()

        # stream the hover setpoint for more than PX4's second, then start offboard
        offboard.set_attitude(Attitude(roll0, pitch0, yaw0, hover[0]))
        time.sleep(1.5)
        offboard.start()
        deadline = time.monotonic() + 5
        while telemetry.flight_mode() != FlightMode.OFFBOARD and time.monotonic() < deadline:
            time.sleep(0.05)
        assert telemetry.flight_mode() == FlightMode.OFFBOARD
        time.sleep(0.5)

        # drive it: a 5-degree roll step; the thrust axis follows
        target = (roll0 + 5.0, pitch0, yaw0)
        before = telemetry.attitude_euler()
        err_before = angle_deg(thrust_axis(*target),
                               thrust_axis(before.roll_deg, before.pitch_deg, before.yaw_deg))
        offboard.set_attitude(Attitude(target[0], target[1], target[2], hover[0]))
        time.sleep(1.0)
        after = telemetry.attitude_euler()
        err_after = angle_deg(thrust_axis(*target),
                              thrust_axis(after.roll_deg, after.pitch_deg, after.yaw_deg))
        print(f"thrust-axis error to the new setpoint: {err_before:.2f} deg before, "
              f"{err_after:.2f} deg 1 s after")
        # ATTITUDE (Euler, 50 Hz) and ATTITUDE_QUATERNION (200 Hz) describe the same attitude:
        # the thrust axis of each, by independent formulas, agree to 0.1 deg (the settled
        # vehicle moves less than that between the two messages)
        q = telemetry.attitude_quaternion()
        axis_q = (2 * (q.x * q.z + q.w * q.y), 2 * (q.y * q.z - q.w * q.x), 1 - 2 * (q.x * q.x + q.y * q.y))
        gap = angle_deg(axis_q, thrust_axis(after.roll_deg, after.pitch_deg, after.yaw_deg))
        print(f"Euler vs quaternion thrust axis: {gap:.4f} deg")
        assert gap < 0.1, gap
        assert err_before > 4.0
        # the onboard attitude loop settles in well under a second; 1 degree covers the yaw
        # it does not track (the scenario's heading policy) and the tool's swing
        assert err_after < 1.0
        assert hold.error is None, hold.error
        assert (176, 0) in hold.acks and (400, 0) in hold.acks, hold.acks
    finally:
        if hold is not None:
            hold.stop.set()
            hold.join(timeout=5)
        if drone is not None:
            drone.destroy()
        if sdk is not None:
            sdk.destroy()
        proc.terminate()
        try:
            out, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate(timeout=10)
        print(err[-3000:])
