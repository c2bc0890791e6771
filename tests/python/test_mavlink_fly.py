"""`smqt fly` against real MAVLink peers written with pymavlink (an implementation independent of
the `mavlink` crate smqt uses).

- Two fake PX4 vehicles and a fake mocap bridge, in this test, follow PX4's offboard rules:
  heartbeats (armed flag, PX4 custom mode main << 16 | sub << 24), ATTITUDE_QUATERNION at
  100 Hz, COMMAND_ACK for every command, and offboard (DO_SET_MODE, main mode 6) accepted only
  after >= 1 s of SET_ATTITUDE_TARGET with no gap over 0.5 s (else TEMPORARILY_REJECTED).
- `test_fly_messages_decode_and_flight_completes`: pymavlink decodes every frame `smqt fly`
  sends; every SET_ATTITUDE_TARGET has a unit quaternion, thrust in [0, 1], type mask 7 (body
  rates ignored), the vehicle's target ids; the setpoint rate is >= 95 % of flight.rate_hz; the
  state machine goes preflight -> arm -> stream -> offboard -> ramp-up -> mission -> ramp-down ->
  thrust-down -> disarm -> done, and the MCAP log reads back with `smqt summary`.
- `test_link_loss_aborts_and_lands_every_vehicle`: one vehicle goes silent in the mission;
  `smqt fly` aborts within the link timeout (+ one tick and the test's polling) and sends
  both vehicles PX4's land mode (AUTO.LAND: main 4, sub 6); exit code 3.

The CLI is `$SMQT_BIN` (or the newest target*/{release,debug}/smqt). Loopback only, free ports
(bound to port 0), every wait bounded.
"""

from __future__ import annotations

import json
import math
import os
import re
import select
import socket
import subprocess
import time
from pathlib import Path

import pytest

from sitl_fleet import flight_toml, smqt_bin, start_sitl, stop

os.environ.setdefault("MAVLINK20", "1")
mavutil = pytest.importorskip("pymavlink.mavutil")
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

RATE_HZ = 100.0


class Peer:
    """A UDP MAVLink 2 peer on a free loopback port that answers whoever sent to it."""

    def __init__(self, sysid: int, compid: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.ground = None
        self.silent = False
        self.received = []  # (t, msg)
        self.bad = 0

    def send(self, msg):
        if self.ground is not None and not self.silent:
            self.sock.sendto(msg.pack(self.mav), self.ground)

    def drain(self, now):
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(4096)
            except BlockingIOError:
                return out
            self.ground = addr
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() == "BAD_DATA":
                    self.bad += 1
                    continue
                self.received.append((now, m))
                out.append(m)


class FakePx4(Peer):
    """PX4's offboard rules, as the test's vehicle."""

    def __init__(self, sysid: int):
        super().__init__(sysid, 1)
        self.sysid = sysid
        self.armed = False
        self.main, self.sub = 1, 0  # MANUAL
        self.stream_since = None
        self.last_sp = None
        self.commands = []  # (t, COMMAND_LONG)

    def custom_mode(self):
        return (self.main << 16) | (self.sub << 24)

    def tick(self, now, send_hb, send_att):
        for m in self.drain(now):
            t = m.get_type()
            if t == "SET_ATTITUDE_TARGET":
                if self.last_sp is None or now - self.last_sp > 0.5:
                    self.stream_since = now
                self.last_sp = now
            elif t == "COMMAND_LONG":
                self.commands.append((now, m))
                self.on_command(now, m)
        if send_hb:
            base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
                mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
            )
            self.send(
                self.mav.heartbeat_encode(
                    mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, base, self.custom_mode(), 4
                )
            )
            self.send(self.mav.sys_status_encode(0, 0, 0, 500, 16000, -1, -1, 0, 0, 0, 0, 0, 0))
        if send_att:
            self.send(self.mav.attitude_quaternion_encode(int(now * 1000), 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))

    def stream_alive(self, now):
        return (
            self.last_sp is not None
            and now - self.last_sp <= 0.5
            and self.stream_since is not None
            and now - self.stream_since >= 1.0
        )

    def on_command(self, now, m):
        result = mavlink2.MAV_RESULT_ACCEPTED
        if m.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = m.param1 == 1.0
        elif m.command == mavlink2.MAV_CMD_DO_SET_MODE:
            main, sub = int(m.param2), int(m.param3)
            if main == 6 and not self.stream_alive(now):
                result = mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
            elif main in (6, 4):
                self.main, self.sub = main, sub
            else:
                result = mavlink2.MAV_RESULT_UNSUPPORTED
        else:
            result = mavlink2.MAV_RESULT_UNSUPPORTED
        gsys, gcomp = m.get_srcSystem(), m.get_srcComponent()
        self.send(self.mav.command_ack_encode(m.command, result, 0, 0, gsys, gcomp))


class FakeMocap(Peer):
    def __init__(self):
        super().__init__(200, 197)

    def tick(self, now):
        self.drain(now)
        nan = [float("nan")] + [0.0] * 20
        self.send(
            self.mav.odometry_encode(
                int(now * 1e6), mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_BODY_FRD,
                0.0, 0.0, -1.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, nan, nan, 0, 0, 0,
            )
        )


def flight_file(tmp: Path, vehicles, mocap, mission_s=2.0, max_tip=100.0) -> Path:
    text = f"""
[flight]
rate_hz = {RATE_HZ}
ramp_s = 0.5
mission_s = {mission_s}
warmup_s = 1.2
[scenario]
builtin = "s2qt-rectangle"
[mocap]
url = "udp://127.0.0.1:{mocap.port}"
system_id = 200
[safety]
max_tip_error = {max_tip}
max_tilt_deg = 60
geofence_min = [-10, -10, -10]
geofence_max = [10, 10, 1]
mocap_timeout_s = 0.3
link_timeout_s = 0.5
"""
    for v in vehicles:
        text += f"""
[[vehicles]]
system_id = {v.sysid}
url = "udp://127.0.0.1:{v.port}"
autopilot = "px4"
thrust_curve = {{ kind = "scenario" }}
"""
    p = tmp / "flight.toml"
    p.write_text(text)
    return p


def run_fleet(proc, vehicles, mocap, budget_s, on_tick=None):
    """Serves the fakes at 100 Hz (heartbeats at 10 Hz) until `proc` exits or the budget ends."""
    t0 = time.monotonic()
    k = 0
    socks = [v.sock for v in vehicles] + [mocap.sock]
    while proc.poll() is None:
        now = time.monotonic() - t0
        if now > budget_s:
            proc.kill()
            pytest.fail(f"smqt fly still running after {budget_s} s")
        select.select(socks, [], [], 0.002)
        for v in vehicles:
            v.tick(now, k % 10 == 0, True)
        mocap.tick(now)
        if on_tick:
            on_tick(now)
        k += 1
        time.sleep(max(0.0, t0 + k * 0.01 - time.monotonic()))
    # what arrived after the exit
    for v in vehicles:
        v.drain(time.monotonic() - t0)
    return time.monotonic() - t0


def test_fly_messages_decode_and_flight_completes(tmp_path):
    exe = smqt_bin()
    vehicles = [FakePx4(1), FakePx4(2)]
    mocap = FakeMocap()
    f = flight_file(tmp_path, vehicles, mocap)
    log = tmp_path / "flight.mcap"
    proc = subprocess.Popen([exe, "fly", str(f), "-o", str(log), "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run_fleet(proc, vehicles, mocap, budget_s=40.0)
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    report = json.loads(out)
    assert report["outcome"] == "done", report
    phases = [t["to"] for t in report["transitions"]]
    assert phases == ["arm", "stream", "offboard", "ramp-up", "mission", "ramp-down", "thrust-down", "disarm", "done"], phases

    for v in vehicles:
        assert v.bad == 0
        sps = [(t, m) for t, m in v.received if m.get_type() == "SET_ATTITUDE_TARGET"]
        assert len(sps) > 100
        for _, m in sps:
            assert abs(math.sqrt(sum(q * q for q in m.q)) - 1.0) < 1e-6, m.q
            assert 0.0 <= m.thrust <= 1.0
            assert m.type_mask == 7
            assert (m.target_system, m.target_component) == (v.sysid, 1)
        # rate over the streaming interval (first to last setpoint)
        span = sps[-1][0] - sps[0][0]
        rate = (len(sps) - 1) / span
        assert rate >= 0.95 * RATE_HZ, (rate, len(sps), span)
        # in preflight, before arming, the vehicle was asked for ATTITUDE_QUATERNION (id 31) at
        # flight.attitude_rate_hz (default 100 Hz: an interval of 10,000 us), about once a second
        streams = [(t, m) for t, m in v.commands if m.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL]
        arms = [t for t, m in v.commands if m.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM]
        assert streams and all((m.param1, m.param2) == (31, 10000) for _, m in streams), streams
        assert streams[0][0] < arms[0] and all(t <= arms[0] for t, _ in streams)
        # offboard was asked only after >= 1 s of setpoints, and armed before
        modes = [(t, m) for t, m in v.commands if m.command == mavlink2.MAV_CMD_DO_SET_MODE and int(m.param2) == 6]
        assert modes and modes[0][0] - sps[0][0] >= 1.0
        # heartbeats from smqt: sysid 245 comp 191, ~1 Hz
        hbs = [t for t, m in v.received if m.get_type() == "HEARTBEAT"]
        assert len(hbs) >= 2
        assert all(m.get_srcSystem() == 245 and m.get_srcComponent() == 191 for _, m in v.received)
    assert not any(v.armed for v in vehicles)
    print(f"setpoint rate: {rate:.2f} Hz, report rate {report['rate_hz']:.2f} Hz")

    # the flight log reads back like a simulation's: its summary is recomputed from the frames,
    # and a flight stores no run outcome (no `smqt.summary` metadata), which `smqt summary` calls
    # a run that did not complete: exit 3 (log_summary::exit_code), whatever the criteria say
    s = subprocess.run([exe, "summary", str(log), "--json"], capture_output=True, text=True, timeout=60)
    assert s.returncode == 3, s.stderr
    summary = json.loads(s.stdout)
    assert summary.get("outcome") is None, summary
    assert summary["scenario"] == "flight of s2qt-rectangle"
    assert 0 < summary["frames"] <= report["ticks"], (summary["frames"], report["ticks"])

    # and plots like one (an SVG that parses as XML)
    fig = tmp_path / "flight.svg"
    pl = subprocess.run([exe, "plot", str(log), "-o", str(fig)], capture_output=True, text=True, timeout=120)
    assert pl.returncode == 0, pl.stderr
    import xml.etree.ElementTree as ET

    assert ET.parse(fig).getroot().tag.endswith("svg")

    # the links' state: /flight/links, JSON with a JSON Schema, 10 Hz and at every transition,
    # read with the independent `mcap` package; its last counters are the report's
    from mcap.reader import make_reader

    with open(log, "rb") as fh:
        reader = make_reader(fh)
        links = []
        for schema, channel, message in reader.iter_messages(topics=["/flight/links"]):
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            assert schema.name == "smqt.flight.Links"
            json.loads(schema.data)
            links.append(json.loads(message.data))
    assert links, "no /flight/links messages"
    span = links[-1]["t"] - links[0]["t"]
    n_transitions = len(report["transitions"])
    assert abs(len(links) - (10.0 * span + n_transitions)) <= n_transitions + 2, (len(links), span)
    phases = [m["phase"] for m in links]
    assert "mission" in phases and phases[-1] in ("done", "disarm")
    for i, v in enumerate(links[-1]["vehicles"]):
        assert v["system_id"] == vehicles[i].sysid
        last = report["links"][i]
        # the log's last message is a tick or two before the report's final count
        assert v["counters"]["accepted"] <= last["accepted"] <= v["counters"]["accepted"] + 50
        assert v["counters"]["wrong_address"] == last["wrong_address"] == 0


def test_link_loss_aborts_and_lands_every_vehicle(tmp_path):
    exe = smqt_bin()
    vehicles = [FakePx4(1), FakePx4(2)]
    mocap = FakeMocap()
    f = flight_file(tmp_path, vehicles, mocap, mission_s=20.0)
    proc = subprocess.Popen([exe, "fly", str(f), "--no-log", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    cut = {}

    def on_tick(now):
        # in the mission (offboard engaged for 1 s), vehicle 1 goes silent
        if "t" not in cut and vehicles[1].main == 6 and any(
            int(m.param2) == 6 for t, m in vehicles[1].commands if now - t > 1.0 and m.command == mavlink2.MAV_CMD_DO_SET_MODE
        ):
            vehicles[1].silent = True
            cut["t"] = now

    run_fleet(proc, vehicles, mocap, budget_s=40.0, on_tick=on_tick)
    out, err = proc.communicate(timeout=10)
    assert "t" in cut, "offboard never engaged"
    assert proc.returncode == 3, (out, err)
    report = json.loads(out)
    assert report["outcome"] == "aborted"
    assert "vehicle 1: link silent" in report["abort_reason"], report["abort_reason"]
    for v in vehicles:
        lands = [t for t, m in v.commands if m.command == mavlink2.MAV_CMD_DO_SET_MODE and (int(m.param2), int(m.param3)) == (4, 6)]
        assert lands, f"vehicle {v.sysid} got no land command"
        delay = lands[0] - cut["t"]
        # link timeout 0.5 s, + last heartbeat up to 0.1 s before the cut, + a tick and polling
        assert 0.4 <= delay <= 0.8, delay
    abort = [t for t in report["transitions"] if t["to"] == "abort"][0]
    print(f"abort {abort['t']:.3f} s: {abort['reason']}; land commands {[round(v.commands[-1][0] - cut['t'], 3) for v in vehicles]}")


def test_sitl_rectangle_closed_loop_over_mavlink(tmp_path):
    """`smqt sitl` (real time) + `smqt fly` on loopback UDP: a 10-s mission of the built-in
    s2qt-rectangle at the scenario's control rate (200 Hz). Tip RMS over the mission < 1 cm and
    within 2x of the in-process run of the same scenario for 10 s, like for like: a flight knows
    only its motion capture, so its figure is the *measured* tip's error, compared with the
    in-process run's measured-tip RMS (`tip_error_measured_rms` of `smqt run --json`; the same
    sensors: 0.5 mm, 0.1 deg, 5 ms). The in-process true-state RMS is printed beside them."""
    exe = smqt_bin()
    sitl_log, flight_log = tmp_path / "sitl.mcap", tmp_path / "flight.mcap"
    sitl, ports = start_sitl("-o", str(sitl_log))
    try:
        text = flight_toml(ports)  # 200 Hz, 2-s ramps, 10-s mission, the built-in s2qt-rectangle
        f = tmp_path / "flight.toml"
        f.write_text(text)
        fly = subprocess.run([exe, "fly", str(f), "-o", str(flight_log), "--json"], capture_output=True,
                             text=True, timeout=90)
        assert fly.returncode == 0, (fly.stdout, fly.stderr)
        report = json.loads(fly.stdout)
        assert report["outcome"] == "done", report
        rms = report["mission_tip_rms"]
        stop(sitl)  # SIGTERM: the SITL finishes its log
        t = subprocess.run([exe, "truth", str(flight_log), "--sitl", str(sitl_log), "--json"],
                           capture_output=True, text=True, timeout=120)
        assert t.returncode == 0, t.stderr
        truth = json.loads(t.stdout)
        run = subprocess.run([exe, "run", "--builtin", "s2qt-rectangle", "--duration", "10", "--json", "--no-log"],
                             capture_output=True, text=True, timeout=300)
        # the seeded in-process run passes the rectangle's criteria (tip RMS 1.3 mm of 10, max 3.8 of 50)
        assert run.returncode == 0, run.stderr
        doc = json.loads(run.stdout)
        assert doc["criteria"] == [], doc["criteria"]
        ref = doc["tip_error_measured_rms"]
        print(
            f"flight: measured tip RMS {rms * 1e3:.2f} mm (max {report['mission_tip_max'] * 1e3:.2f} mm) over the "
            f"mission, {report['rate_hz']:.1f} Hz, "
            f"late {report['late_ticks']}; in-process: measured {ref * 1e3:.2f} mm, true {doc['tip_error_rms'] * 1e3:.2f} mm; "
            f"flight true (`smqt truth`): RMS {truth['tip_rms'] * 1e3:.2f} mm, max {truth['tip_max'] * 1e3:.2f} mm, "
            f"mean {[round(x * 1e3, 2) for x in truth['tip_error_mean_world']]} mm, at +/-1 ms "
            f"{[round(x * 1e3, 2) if x else None for x in truth['tip_rms_shifted']]} mm"
        )
        assert rms < 0.01
        assert rms <= 2.0 * ref
        # the true error (SITL plant, `smqt truth`): 1.83 mm on 2026-12-25 (in-process 1.25 mm);
        # below the measured one over the same frames (the mocap's noise and lag add to it)
        assert truth["tip_rms"] < truth["measured_tip_rms"], truth
    finally:
        stop(sitl)


def test_fly_check_validates_and_sends_nothing(tmp_path):
    """`smqt fly --check` validates the flight file, its scenario, key and URLs, exits 0 and
    sends nothing: the vehicles' and the mocap's sockets stay silent."""
    exe = smqt_bin()
    vehicles = [FakePx4(1), FakePx4(2)]
    mocap = FakeMocap()
    f = flight_file(tmp_path, vehicles, mocap)
    r = subprocess.run([exe, "fly", "--check", str(f)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "ok (nothing sent)" in r.stdout and "vehicle 1: system 2" in r.stdout, r.stdout
    time.sleep(0.3)
    for p in vehicles + [mocap]:
        try:
            data = p.sock.recv(4096)
        except BlockingIOError:
            data = None
        assert data is None, data


# (what to change in a good flight file, the key the error must name, words in the message)
HOSTILE_FLIGHTS = [
    ("warmup_s = 1.2", "warmup_s = 1.2\nsystem_id = 200", "mocap.system_id", "unique"),
    ("__VEHICLE1__", "system_id = 1", "vehicles[1].system_id", "used twice"),
    ("__VEHICLE1__", "system_id = 200", "vehicles[1].system_id", "unique"),
    ("__MOCAP_URL__", "udp://127.0.0.1:0", "mocap.url", "port 0"),
    ("__MOCAP_URL__", "udp://255.255.255.255:14550", "mocap.url", "broadcast"),
    ("__MOCAP_URL__", "udp://0.0.0.0:14550", "mocap.url", "unspecified"),
    ("__MOCAP_URL__", "serial:///dev/ttyUSB0:0", "mocap.url", "baud"),
    # a URL of no accepted form names the forms; a host name; pymavlink's listening `udp:`
    ("__MOCAP_URL__", "mavlink://127.0.0.1:14550", "mocap.url", "accepted: udpin://IP:PORT (listen)"),
    ("__MOCAP_URL__", "tcp://localhost:5760", "mocap.url", "no host names"),
    ("__MOCAP_URL__", "udp:127.0.0.1:14550", "mocap.url", "write udpin://IP:PORT"),
    ("mission_s = 2.0", "mission_s = 1e308", "flight.mission_s", "3600"),
    ("warmup_s = 1.2", "warmup_s = 1.2\npreflight_timeout_s = 1e308", "flight.preflight_timeout_s", "600"),
    ("mocap_timeout_s = 0.3", "mocap_timeout_s = 1e308", "safety.mocap_timeout_s", "10"),
]


@pytest.mark.parametrize("old,new,key,words", HOSTILE_FLIGHTS)
def test_fly_check_refuses_each_unflyable_class(tmp_path, old, new, key, words):
    """Every class `smqt fly` used to accept and then fail on (ids that collide, a port 0 or
    broadcast peer, baud 0, durations of 1e308 s): `--check` (and the flight itself) refuses it
    with exit 2, `file:line:column` and the key."""
    exe = smqt_bin()
    vehicles = [FakePx4(1), FakePx4(2)]
    mocap = FakeMocap()
    text = flight_file(tmp_path, vehicles, mocap).read_text()
    if old == "__VEHICLE1__":
        text = text.replace("system_id = 2\n", new + "\n")
    elif old == "__MOCAP_URL__":
        text = text.replace(f"udp://127.0.0.1:{mocap.port}", new)
    else:
        assert old in text, old
        text = text.replace(old, new, 1)
    f = tmp_path / "bad.toml"
    f.write_text(text)
    for args in (["fly", "--check", str(f)], ["fly", str(f), "--no-log"]):
        r = subprocess.run([exe, *args], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2, (args, r.returncode, r.stdout, r.stderr)
        assert re.search(rf"bad\.toml:\d+:\d+", r.stderr), r.stderr
        assert key in r.stderr and words in r.stderr, r.stderr
    # nothing was sent to anyone
    for p in vehicles + [mocap]:
        with pytest.raises(BlockingIOError):
            p.sock.recv(4096)


def test_a_key_file_on_dev_zero_is_refused_at_once(tmp_path):
    """A signing key file on /dev/zero used to be read forever (and ignored Ctrl-C): it is read
    bounded, refused "too large", exit 2, within seconds."""
    exe = smqt_bin()
    vehicles = [FakePx4(1), FakePx4(2)]
    mocap = FakeMocap()
    text = flight_file(tmp_path, vehicles, mocap).read_text()
    text = text.replace("warmup_s = 1.2", 'warmup_s = 1.2\nsigning_key_file = "/dev/zero"')
    f = tmp_path / "zero.toml"
    f.write_text(text)
    t0 = time.monotonic()
    r = subprocess.run([exe, "fly", "--check", str(f)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2, r.stderr
    assert "too large" in r.stderr and "flight.signing_key_file" in r.stderr, r.stderr
    assert time.monotonic() - t0 < 20


def test_sitl_ardupilot_booted_in_land_flies_and_ends_disarmed(tmp_path):
    """`smqt sitl --autopilot ardupilot --ardupilot-boot-mode land` (ArduCopter's rules: LAND not
    armable, setpoints dropped outside GUIDED_NOGPS, disarm refused in the air) + `smqt fly`
    with `autopilot = "ardupilot"`: GUIDED_NOGPS is asked for disarmed before the arm, the flight
    is done only once every vehicle is disarmed, and the SITL never dropped a setpoint."""
    exe = smqt_bin()
    sitl, ports = start_sitl("--autopilot", "ardupilot", "--ardupilot-boot-mode", "land")
    try:
        text = flight_toml(ports, mission_s=2.0, ramp_s=1.0).replace(
            'thrust_curve = { kind = "scenario" }', 'autopilot = "ardupilot"\nthrust_curve = { kind = "scenario" }'
        )
        f = tmp_path / "flight.toml"
        f.write_text(text)
        fly = subprocess.run([exe, "fly", str(f), "--no-log", "--json"], capture_output=True, text=True, timeout=120)
        assert fly.returncode == 0, (fly.stdout, fly.stderr)
        report = json.loads(fly.stdout)
        phases = [t["to"] for t in report["transitions"]]
        assert report["outcome"] == "done" and phases[:3] == ["mode", "arm", "stream"], (report["abort_reason"], phases)
        assert "vehicle 0: LAND disarmed" in report["transitions"][0]["reason"]
    finally:
        _, err = stop(sitl)
    assert "dropped" not in err, err[-3000:]
    for k in (0, 1):
        notes = [l for l in err.splitlines() if f"vehicle {k}" in l and "armed" in l]
        assert notes and "disarmed" in notes[-1], notes
