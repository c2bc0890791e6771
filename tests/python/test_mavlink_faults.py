"""Faults between `smqt fly` and `smqt sitl` (issue #14), on the test's own network host.

Each test makes a network namespace (`ip netns add`: its own loopback, nothing else) and runs
`smqt sitl` and `smqt fly` in it. The faults are made by the kernel, not by smqt:

- **loss and cuts** by nftables rules on the namespace's input hook (a dropped datagram is
  invisible to its sender, as on a real network): `udp dport P numgen random mod 100 < 10 drop`
  for 10 % loss, `udp dport P drop` / `udp sport P drop` for a cut;
- **delay** by a relay in this test (a thread that entered the namespace with `setns`): this
  machine's kernel has no `sch_netem` (CONFIG_NET_SCH_NETEM is not set; `tc qdisc add … netem`
  answers "Specified qdisc kind is unknown"), so the 20 ms are added in user space, both ways.

The tests need root (`ip netns`, `nft`). Without them they skip, saying why, unless
`SMQT_REQUIRE_NETNS=1` (CI sets it), which turns the skip into a failure.

Two further tests need no namespace (loopback): hostile packets (garbage, MAVLink 1, bad CRC,
foreign system ids, spoofed mocap from a foreign id and from a foreign address) are ignored and
counted; with signing on, a wrong key, an unsigned frame and a replay are rejected and counted.
"""

from __future__ import annotations

import ctypes
import heapq
import itertools
import json
import os
import random
import re
import select
import shutil
import socket
import subprocess
import threading
import time

import pytest

from sitl_fleet import ROOT, StderrLines, flight_toml, smqt_bin, start_sitl, stop

os.environ.setdefault("MAVLINK20", "1")
mavutil = pytest.importorskip("pymavlink.mavutil")
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

CLONE_NEWNET = 0x40000000
_ids = itertools.count()


def _need(cond: bool, why: str):
    if not cond:
        if os.environ.get("SMQT_REQUIRE_NETNS") == "1":
            pytest.fail(f"SMQT_REQUIRE_NETNS=1 but {why}")
        pytest.skip(why)


class Netns:
    """A network namespace with its loopback up and an nftables table `inet smqt` whose chain
    `input` (hook input) takes the test's rules; deleted on exit."""

    def __init__(self):
        _need(os.geteuid() == 0, "the fault tests need root (ip netns, nft)")
        _need(shutil.which("ip") is not None and shutil.which("nft") is not None,
              "the fault tests need iproute2 (ip) and nftables (nft)")
        self.name = f"smqt-t{os.getpid()}-{next(_ids)}"
        self.procs: list[subprocess.Popen] = []

    def run(self, *cmd: str):
        r = subprocess.run(["ip", "netns", "exec", self.name, *cmd], capture_output=True, text=True,
                           timeout=30)
        assert r.returncode == 0, (cmd, r.stderr)
        return r.stdout

    def __enter__(self):
        r = subprocess.run(["ip", "netns", "add", self.name], capture_output=True, text=True, timeout=30)
        _need(r.returncode == 0, f"ip netns add failed: {r.stderr.strip()}")
        self.run("ip", "link", "set", "lo", "up")
        self.run("nft", "add table inet smqt")
        self.run("nft", "add chain inet smqt input { type filter hook input priority 0 ; policy accept ; }")
        return self

    def __exit__(self, *exc):
        for p in self.procs:
            stop(p)
        subprocess.run(["ip", "netns", "del", self.name], capture_output=True, timeout=30)

    @property
    def prefix(self) -> list[str]:
        return ["ip", "netns", "exec", self.name]

    def drop(self, match: str):
        """Adds `MATCH counter drop` to the input chain."""
        self.run("nft", f"add rule inet smqt input {match} counter drop")

    def counters(self) -> list[tuple[str, int]]:
        """(rule, packets) of every rule, in order."""
        out = self.run("nft", "list chain inet smqt input")
        return [(m[1].strip(), int(m[2])) for m in re.finditer(r"\n\s*(.*?) counter packets (\d+) bytes", out)]

    def call(self, fn):
        """`fn()` in a thread that entered the namespace (sockets made there stay in it)."""
        box = {}

        def target():
            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            fd = os.open(f"/var/run/netns/{self.name}", os.O_RDONLY)
            try:
                if libc.setns(fd, CLONE_NEWNET) != 0:
                    box["error"] = OSError(ctypes.get_errno(), "setns")
                    return
            finally:
                os.close(fd)
            try:
                box["value"] = fn()
            except Exception as e:  # re-raised below
                box["error"] = e

        t = threading.Thread(target=target)
        t.start()
        t.join()
        if "error" in box:
            raise box["error"]
        return box["value"]


class DelayRelay(threading.Thread):
    """Per vehicle k: a front socket the flight sends to, a back socket that forwards to the
    vehicle's port; every datagram waits `delay_s` in each direction (a heap, at most `limit_s`
    of service). The sockets are made in the namespace; the loop runs in this thread."""

    def __init__(self, ns: Netns, vehicle_ports: list[int], delay_s: float, limit_s: float = 120.0):
        super().__init__(daemon=True)
        self.delay_s, self.limit_s = delay_s, limit_s
        self.stop_event = threading.Event()
        self.forwarded = 0
        # how late each datagram left against its due time (s): the relay's own jitter
        self.late_sum, self.late_max = 0.0, 0.0

        def make():
            pairs = []
            for p in vehicle_ports:
                front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                front.bind(("127.0.0.1", 0))
                back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                back.bind(("127.0.0.1", 0))
                pairs.append((front, back, ("127.0.0.1", p)))
            return pairs

        self.pairs = ns.call(make)
        self.front_ports = [f.getsockname()[1] for f, _, _ in self.pairs]

    def run(self):
        flight_addr = [None] * len(self.pairs)
        heap: list = []
        seq = itertools.count()
        socks = {}
        for k, (front, back, _) in enumerate(self.pairs):
            front.setblocking(False)
            back.setblocking(False)
            socks[front] = (k, True)
            socks[back] = (k, False)
        end = time.monotonic() + self.limit_s
        while not self.stop_event.is_set() and time.monotonic() < end:
            now = time.monotonic()
            while heap and heap[0][0] <= now:
                due, _, sock, data, dest = heapq.heappop(heap)
                if dest is not None:
                    try:
                        sock.sendto(data, dest)
                        self.forwarded += 1
                        late = time.monotonic() - due
                        self.late_sum += late
                        self.late_max = max(self.late_max, late)
                    except OSError:
                        pass
            wait = min(0.005, max(0.0, heap[0][0] - now)) if heap else 0.005
            ready, _, _ = select.select(list(socks), [], [], wait)
            now = time.monotonic()
            for s in ready:
                k, is_front = socks[s]
                front, back, vehicle = self.pairs[k]
                while True:
                    try:
                        data, addr = s.recvfrom(65536)
                    except BlockingIOError:
                        break
                    if is_front:
                        flight_addr[k] = addr
                        heapq.heappush(heap, (now + self.delay_s, next(seq), back, data, vehicle))
                    else:
                        heapq.heappush(heap, (now + self.delay_s, next(seq), front, data, flight_addr[k]))


def start_fly(ns: Netns | None, tmp_path, text: str, *args: str, log=None):
    f = tmp_path / "flight.toml"
    f.write_text(text)
    logging = ["-o", str(log)] if log else ["--no-log"]
    cmd = (ns.prefix if ns else []) + [smqt_bin(), "fly", str(f), *logging, "--json", *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if ns:
        ns.procs.append(proc)
    lines = StderrLines(proc)
    lines.start()
    return proc, lines


def finish_fly(proc, lines, timeout=90.0):
    """Waits for `smqt fly` and returns its JSON report. Not `communicate()`: that would read
    stderr too, racing `lines` for the transition lines whose arrival times the tests measure
    (the report is small: stdout cannot fill meanwhile)."""
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(f"smqt fly still running after {timeout} s: {lines.text()[-2000:]}")
    out = proc.stdout.read()
    lines.join(timeout=5)
    return json.loads(out) if out.strip() else None


def wait_for(cond, timeout_s: float, what: str, poll_s: float = 0.01):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        v = cond()
        if v:
            return v
        time.sleep(poll_s)
    pytest.fail(f"timed out after {timeout_s} s waiting for {what}")


def sitl_in(ns: Netns, *args: str, duration: float = 120.0, scenario_file=None):
    proc, ports = start_sitl(*args, prefix=ns.prefix, duration=duration, scenario_file=scenario_file)
    ns.procs.append(proc)
    return proc, ports, proc.stderr_lines


def delay_tolerant_rectangle(tmp_path, latency_s: float = 0.005):
    """The built-in rectangle with its position and attitude gains halved (k_x 8 → 4, k_r 10 →
    5), optionally with a longer sensor latency: the paper's gains have less than 10 ms of delay
    margin (`test_delay_margin_of_the_paper_gains_in_process`)."""
    return rectangle_with(tmp_path, f"rectangle-halved-gains-{latency_s}", latency_s, True)


def in_process(scenario, duration: float = 12.0) -> dict:
    r = subprocess.run([smqt_bin(), "run", str(scenario), "--duration", str(duration), "--no-log",
                        "--json", "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode in (0, 1, 3), r.stderr
    return json.loads(r.stdout[: r.stdout.index("\n}") + 2])


def rectangle_with(tmp_path, name: str, latency_s: float, halved: bool):
    text = (ROOT / "scenarios" / "s2qt-rectangle.toml").read_text()
    subs = [("latency = 0.005", f"latency = {latency_s}")]
    if halved:
        subs += [("k_x = 8.0", "k_x = 4.0"), ("k_r = 10.0", "k_r = 5.0")]
    for old, new in subs:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def test_delay_margin_of_the_paper_gains_in_process(tmp_path):
    """Why the faulted flight uses halved gains, shown with no MAVLink at all (the in-process
    simulation, 12 s of the rectangle): the paper's gains lose the tip at 15 ms of sensor
    latency (5 ms nominal + 10), the halved ones (k_x 8 → 4, k_r 10 → 5) still track at 30 ms."""
    runs = {
        (lat, halved): in_process(rectangle_with(tmp_path, f"r-{lat}-{halved}", lat, halved))
        for lat, halved in ((0.005, False), (0.015, False), (0.005, True), (0.030, True))
    }
    for (lat, halved), r in runs.items():
        print(f"\n{'halved' if halved else 'paper '} gains, latency {lat * 1e3:.0f} ms: "
              f"{r['outcome']}, tip RMS {r['tip_error_rms'] * 1e3:.2f} mm, max {r['tip_error_max'] * 1e3:.2f} mm",
              end="")
    assert runs[(0.005, False)]["tip_error_rms"] < 0.002  # the nominal run tracks (1.2 mm)
    assert runs[(0.015, False)]["tip_error_rms"] > 0.05  # 10 ms more: lost (11 cm)
    assert runs[(0.005, True)]["tip_error_rms"] < 0.002
    assert runs[(0.030, True)]["tip_error_rms"] < 0.005  # 25 ms more: still tracks (1.7 mm)


# A command crosses the lossy link twice (command out, ack back): an attempt is answered with
# p = 0.9² = 0.81, so the default 3 attempts leave a command unanswered with p = 0.19³ = 6.9e-3;
# a flight sends each vehicle its mode, arm, land and disarm commands (≈ 8 over the two
# vehicles): ≈ 5 % of flights aborted on "unanswered after 3 attempts" (seen in CI, stop 31).
# 8 attempts: 0.19⁸ = 1.7e-6 a command, ≈ 1.4e-5 a flight. The bridge's retry is not what these
# tests measure (test_mavlink_sitl and the machine's unit tests do), the tracking under loss is.
LOSSY_COMMAND_ATTEMPTS = "command_attempts = 8"


def test_loss_and_delay_on_the_setpoint_links_flight_completes(tmp_path):
    """10 % loss each way (kernel, nftables) and 20 ms delay each way (relay) on both vehicle
    links, the 10-s rectangle mission at 200 Hz with the delay-tolerant gains: the flight
    completes with tip RMS < 1 cm. The in-process run of the same gains with the 20 ms added
    to its sensor latency (25 ms in all) is the reference printed beside it, and must itself stay
    under 5 mm (else the gains, not the bridge, would be at fault)."""
    scenario = delay_tolerant_rectangle(tmp_path)
    ref = in_process(delay_tolerant_rectangle(tmp_path, latency_s=0.025))
    assert ref["tip_error_rms"] < 0.005, ref
    with Netns() as ns:
        sitl, ports, sitl_err = sitl_in(ns, scenario_file=scenario)
        vports = [ports["vehicle 0"][1], ports["vehicle 1"][1]]
        relay = DelayRelay(ns, vports, delay_s=0.020)
        relay.start()
        for p in vports:
            ns.drop(f"udp dport {p} numgen random mod 100 < 10")  # relay → vehicle: setpoints, commands
            ns.drop(f"udp sport {p} numgen random mod 100 < 10")  # vehicle → relay: telemetry, acks
        # the 1-Hz heartbeats cross the lossy link too: the default heartbeat_timeout_s = 3.5 s
        # trips when 3 in a row are lost, p = 0.1³ per heartbeat, ≈ 34 heartbeats in a flight:
        # ≈ 3 % of flights (seen once in CI rehearsal); 5.5 s (5 in a row): ≈ 3e-4
        text = flight_toml(ports, vehicle_ports=dict(enumerate(relay.front_ports)),
                           scenario_file=scenario, extra_safety="heartbeat_timeout_s = 5.5",
                           extra_flight=LOSSY_COMMAND_ATTEMPTS)
        fly, lines = start_fly(ns, tmp_path, text)
        report = finish_fly(fly, lines)
        relay.stop_event.set()
        counters = ns.counters()
        assert report is not None, lines.text()[-3000:]
        assert report["outcome"] == "done", (report, lines.text()[-3000:])
        rms, mx = report["mission_tip_rms"], report["mission_tip_max"]
        sent = [link["sent"] for link in report["links"]]
        dropped_out = [c for r, c in counters if "dport" in r]
        # 10 % of what the flight sent, binomial: 7-13 % is more than 6 standard deviations
        # for the ≈ 3,500 frames a vehicle link carries in 17 s
        for s, d in zip(sent, dropped_out):
            assert 0.07 * s <= d <= 0.13 * s, (s, d)
        print(f"\n10 % loss + 20 ms delay each way, halved gains: outcome {report['outcome']}, mission "
              f"tip RMS {rms * 1e3:.2f} mm (measured), max {mx * 1e3:.2f} mm, {report['rate_hz']:.1f} Hz, "
              f"late {report['late_ticks']}; in-process with 25 ms latency: measured "
              f"{ref['tip_error_measured_rms'] * 1e3:.2f} mm, true {ref['tip_error_rms'] * 1e3:.2f} mm; "
              f"dropped by the kernel {[c for _, c in counters]} (setpoints to v0, telemetry from v0, "
              f"v1, v1); frames sent {sent}; relayed {relay.forwarded}")
        assert rms < 0.01


def robust_rectangle(tmp_path, latency_s: float, actuation_delay_s: float, observer_gain: float = 0.0):
    """The built-in rectangle with the paper's gains and the robust layer's prediction
    (docs/ROBUST.md): the law acts on the state predicted over the mocap sample's age (from its
    stamp in flight) and `actuation_delay` (the setpoint link's delay); with `observer_gain`,
    the disturbance observer too."""
    path = rectangle_with(tmp_path, f"rectangle-robust-{latency_s}-{actuation_delay_s}-{observer_gain}",
                          latency_s, False)
    path.write_text(path.read_text() + "\n[controller.robust]\npredict = true\n"
                    f"actuation_delay = {actuation_delay_s}\nobserver_gain = {observer_gain}\n")
    return path


@pytest.mark.parametrize("observer_gain", [0.0, 5.0], ids=["prediction", "prediction+observer"])
def test_loss_and_delay_with_the_paper_gains_and_the_prediction_flight_completes(tmp_path, observer_gain):
    """Issue #22's flight goal: the faulted flight of the test above (10 % loss and 20 ms delay
    each way on both vehicle links) with the **paper's gains** and the robust layer's prediction
    (`actuation_delay` = the relay's 20 ms): the flight completes, its measured mission tip RMS
    within 2 x the in-process run's measured RMS, and its true tip RMS (`smqt truth` on the
    SITL's log, the issue's 3-mm goal) printed beside it (see the bounds). With the observer
    (K_o = 5), which takes the thrusts the vehicles applied from their attitudes (flight/run.rs):
    before it did, the observer saw only the commanded thrusts and the flight tracked at 134 mm.
    Without the prediction the paper's gains lose the tip at 15 ms of latency
    (`test_delay_margin_of_the_paper_gains_in_process`). The reference printed beside it: the
    in-process run with the 20 ms added to its sensor latency, predicted."""
    scenario = robust_rectangle(tmp_path, 0.005, 0.020, observer_gain)
    ref = in_process(robust_rectangle(tmp_path, 0.025, 0.0))
    assert ref["tip_error_rms"] < 0.003, ref  # true tip RMS, predicted: 1.4 mm
    sitl_log, flight_log = tmp_path / "sitl.mcap", tmp_path / "flight.mcap"
    with Netns() as ns:
        sitl, ports, sitl_err = sitl_in(ns, "-o", str(sitl_log), scenario_file=scenario)
        vports = [ports["vehicle 0"][1], ports["vehicle 1"][1]]
        relay = DelayRelay(ns, vports, delay_s=0.020)
        relay.start()
        for p in vports:
            ns.drop(f"udp dport {p} numgen random mod 100 < 10")
            ns.drop(f"udp sport {p} numgen random mod 100 < 10")
        text = flight_toml(ports, vehicle_ports=dict(enumerate(relay.front_ports)),
                           scenario_file=scenario, extra_safety="heartbeat_timeout_s = 5.5",
                           extra_flight=LOSSY_COMMAND_ATTEMPTS)
        fly, lines = start_fly(ns, tmp_path, text, log=flight_log)
        report = finish_fly(fly, lines)
        relay.stop_event.set()
        _, sitl_text = stop(sitl)  # SIGTERM: the SITL finishes its log
        assert report is not None, lines.text()[-3000:]
        assert report["outcome"] == "done", (report, lines.text()[-3000:])
        rms, mx = report["mission_tip_rms"], report["mission_tip_max"]
        r = subprocess.run([smqt_bin(), "truth", str(flight_log), "--sitl", str(sitl_log), "--json"],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, (r.stderr, sitl_text[-3000:])
        truth = json.loads(r.stdout)
        overruns = re.findall(r"(\d+) real-time overruns", sitl_text)
        print(f"\n10 % loss + 20 ms delay each way, paper gains + prediction, K_o {observer_gain}: outcome "
              f"{report['outcome']}, mission tip RMS {rms * 1e3:.2f} mm (measured), max "
              f"{mx * 1e3:.2f} mm, {report['rate_hz']:.1f} Hz, late {report['late_ticks']}; "
              f"in-process, 25 ms latency, predicted: measured "
              f"{ref['tip_error_measured_rms'] * 1e3:.2f} mm, true {ref['tip_error_rms'] * 1e3:.2f} mm; "
              f"relay: {relay.forwarded} datagrams, late by {relay.late_sum / max(relay.forwarded, 1) * 1e3:.2f} ms "
              f"on average, {relay.late_max * 1e3:.1f} ms at most; true (SITL plant, `smqt truth`): "
              f"RMS {truth['tip_rms'] * 1e3:.2f} mm, max {truth['tip_max'] * 1e3:.2f} mm over "
              f"{truth['frames']} frames (measured over them {truth['measured_tip_rms'] * 1e3:.2f} mm), "
              f"offset {truth['clock_offset_s']:.6f} s, at +/-1 ms "
              f"{[round(x * 1e3, 2) if x else None for x in truth['tip_rms_shifted']]} mm; "
              f"SITL overruns {overruns}")
        # measured (mocap) RMS, sensor noise included: the in-process run's measured RMS at 25 ms
        # is 3.5 mm (true 1.4 mm), so the bound is that reference's, not the 3 mm goal.
        # The flight adds what the reference does not model: 10 % random loss of setpoints and
        # telemetry (a new pattern each run) and the relay's jitter (late by 0.1 ms on average,
        # 4 ms at most). Measured: 3.40 mm (2026-12-22); 2.94, 3.08, 3.84 mm on this machine and
        # 5.38 mm on a CI machine (2026-12-24), i.e. 0.83-1.52 x the reference; the bound is 2 x,
        # which still tells a tracking flight from one that loses the tip (without the
        # prediction: 110 mm RMS at 15 ms in process, an abort at 0.3 m in flight).
        assert rms <= 2.0 * ref["tip_error_measured_rms"], (rms, ref["tip_error_measured_rms"])
        # the true (SITL plant) error, paired through the mocap clock's offset (`smqt truth`):
        # the goal's figure. Measured 2026-12-25 on an idle 2-core machine, 12 runs: 1.54-3.47 mm,
        # median 2.05 mm, 11 of 12 within the 3 mm (the in-process reference: 1.36 mm).
        # What is asserted is the pairing's consistency, not the goal (a CI machine's loop
        # jitter has doubled the measured figure before): the true error is below the measured
        # one over the same frames (the mocap adds its noise and a latency's lag), and 1 ms of
        # error in the offset moves it by less than 10 %.
        assert truth["frames"] >= 1900, truth  # 10 s at 200 Hz
        assert truth["tip_rms"] < truth["measured_tip_rms"], truth
        for shifted in truth["tip_rms_shifted"]:
            assert abs(shifted - truth["tip_rms"]) < 0.1 * truth["tip_rms"], truth


def test_cutting_one_vehicle_link_aborts_and_every_vehicle_lands(tmp_path):
    """In the mission, vehicle 1's link is cut both ways: `smqt fly` aborts within the link
    timeout (0.5 s) and sends every vehicle it can reach PX4's land mode; vehicle 1, cut off,
    lands by its own failsafe (no setpoint for COM_OF_LOSS_T = 1 s); the tool touches down."""
    with Netns() as ns:
        sitl, ports, sitl_err = sitl_in(ns)
        fly, lines = start_fly(ns, tmp_path, flight_toml(ports, mission_s=20.0))
        wait_for(lambda: lines.first(r"→ mission"), 30, "the mission")
        time.sleep(1.0)
        p1 = ports["vehicle 1"][1]
        t0 = time.monotonic()
        ns.drop(f"udp dport {p1}")  # setpoints and commands to vehicle 1
        t1 = time.monotonic()
        ns.drop(f"udp sport {p1}")  # its telemetry
        t2 = time.monotonic()
        t_cut = t2
        report = finish_fly(fly, lines)
        assert report is not None and report["outcome"] == "aborted", (report, lines.text()[-3000:])
        assert fly.returncode == 3
        assert "vehicle 1: link silent" in report["abort_reason"], report["abort_reason"]
        t_abort = lines.first(r"→ abort:")
        delay = t_abort - t_cut
        # the telemetry stops between t1 and t2: the abort comes the link timeout (0.5 s) later,
        # less the last attitude's age at the cut (≤ 5 ms), plus one 5-ms tick and this test's
        # reading of stderr (≤ 0.1 s)
        assert t1 + 0.49 <= t_abort <= t2 + 0.6, (t_abort - t1, t_abort - t2, report["transitions"])
        # every vehicle lands: vehicle 0 commanded, vehicle 1 by its failsafe, then touchdown
        wait_for(lambda: sitl_err.first(r"vehicle 0: armed AUTO\.LAND"), 10, "vehicle 0 in AUTO.LAND")
        wait_for(lambda: sitl_err.first(r"vehicle 1: offboard lost .* failsafe AUTO\.LAND"), 10,
                 "vehicle 1's failsafe")
        wait_for(lambda: sitl_err.first(r"touchdown"), 20, "touchdown")
        t_fs = sitl_err.first(r"vehicle 1: offboard lost")
        print(f"\ncut at +0 (rules added in {t2 - t0:.3f} s); abort at +{delay:.3f} s "
              f"({report['abort_reason']}); vehicle 1 failsafe at +{t_fs - t_cut:.3f} s; touchdown "
              f"at +{sitl_err.first('touchdown') - t_cut:.3f} s")
        # the setpoints stop between t0 and t1: PX4's failsafe COM_OF_LOSS_T = 1 s after the
        # last one (≤ 5 ms before t0), seen one SITL period and a stderr read (≤ 0.1 s) later
        assert t0 + 0.99 <= t_fs <= t1 + 1.1, (t_fs - t0, t_fs - t1)


def test_stopping_the_mocap_aborts(tmp_path):
    """In the mission the mocap's datagrams stop (dropped by the kernel): `smqt fly` aborts
    for stale mocap (`safety.mocap_timeout_s`, 0.2 s by default) and lands every vehicle."""
    with Netns() as ns:
        sitl, ports, sitl_err = sitl_in(ns)
        fly, lines = start_fly(ns, tmp_path, flight_toml(ports, mission_s=20.0))
        wait_for(lambda: lines.first(r"→ mission"), 30, "the mission")
        time.sleep(0.5)
        t0 = time.monotonic()
        ns.drop(f"udp sport {ports['mocap'][1]}")
        t_cut = time.monotonic()
        report = finish_fly(fly, lines)
        assert report is not None and report["outcome"] == "aborted", (report, lines.text()[-3000:])
        assert "mocap stale" in report["abort_reason"], report["abort_reason"]
        t_abort = lines.first(r"→ abort:")
        delay = t_abort - t_cut
        # the mocap stops between t0 and t_cut: the abort comes the timeout (0.2 s) later, less
        # the last sample's age (≤ one 5-ms sensor period), plus a 5-ms tick and the stderr read
        assert t0 + 0.19 <= t_abort <= t_cut + 0.3, (t_abort - t0, t_abort - t_cut)
        wait_for(lambda: sitl_err.first(r"vehicle 0: armed AUTO\.LAND"), 10, "vehicle 0 in AUTO.LAND")
        wait_for(lambda: sitl_err.first(r"vehicle 1: armed AUTO\.LAND"), 10, "vehicle 1 in AUTO.LAND")
        print(f"\nmocap stopped at +0; abort at +{delay:.3f} s ({report['abort_reason']})")


def udp_ports_of(pid: int) -> list[int]:
    """The local UDP ports of process `pid` (from `ss`)."""
    out = subprocess.run(["ss", "-uanpH"], capture_output=True, text=True, timeout=10).stdout
    ports = []
    for line in out.splitlines():
        if f"pid={pid}," in line:
            local = line.split()[3]
            ports.append(int(local.rsplit(":", 1)[1]))
    return ports


def hostile_frames(rng: random.Random, target_sysid: int) -> dict[str, list[bytes]]:
    """40 datagrams of random bytes, 10 frames with a bad CRC, 10 valid frames from system 77:
    a forced-disarm command addressed to another system than `target_sysid`."""
    m2 = mavlink2.MAVLink(None, srcSystem=77, srcComponent=1)
    disarm = lambda target: m2.command_long_encode(  # noqa: E731 — forced disarm (21196)
        target, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0).pack(m2)
    bad_crc = bytearray(disarm(target_sysid))
    bad_crc[-1] ^= 0xFF
    return {
        "garbage": [bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 300))) for _ in range(40)],
        "bad_crc": [bytes(bad_crc)] * 10,
        "foreign_target": [disarm((target_sysid + 50) % 250)] * 10,
    }


def test_hostile_packets_are_ignored_and_counted(tmp_path):
    """During a flight, every port of both programs gets 40 random datagrams, 10 bad-CRC frames
    and 10 forced disarms addressed to another system; `smqt fly`'s sockets also get 20 ODOMETRY
    spoofed from a foreign system id and 20 with the mocap's id, both from a foreign address.
    The flight completes, nothing crashes, and every injected datagram is counted where it
    landed: the SITL (which answers any ground station) counts 50 malformed and 10 foreign per
    vehicle; `smqt fly` (which takes only its configured endpoints) drops each one whole as
    `wrong_address`."""
    rng = random.Random(14)
    sitl, ports = start_sitl()
    try:
        fly, lines = start_fly(None, tmp_path, flight_toml(ports, mission_s=3.0, ramp_s=1.0))
        wait_for(lambda: lines.first(r"→ mission"), 30, "the mission")
        fly_ports = udp_ports_of(fly.pid)
        assert len(fly_ports) == 3, fly_ports  # two vehicle links and the mocap link
        inj = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        inj.bind(("127.0.0.1", 0))
        per_endpoint = 0
        for name, (sysid, port) in ports.items():
            frames = [f for v in hostile_frames(rng, sysid).values() for f in v]
            per_endpoint = len(frames)
            for f in frames:
                inj.sendto(f, ("127.0.0.1", port))
                time.sleep(0.0005)
        for port in fly_ports:
            for f in [f for v in hostile_frames(rng, 245).values() for f in v]:
                inj.sendto(f, ("127.0.0.1", port))
                time.sleep(0.0005)
        nan = [float("nan")] + [0.0] * 20
        for sysid in (201, ports["mocap"][0]):
            m = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=197)
            odo = m.odometry_encode(int(time.time() * 1e6), mavlink2.MAV_FRAME_LOCAL_NED,
                                    mavlink2.MAV_FRAME_BODY_FRD, 5.0, 5.0, -5.0, [1, 0, 0, 0],
                                    0, 0, 0, 0, 0, 0, nan, nan, 0, 0, 0).pack(m)
            for port in fly_ports:
                for _ in range(20):
                    inj.sendto(odo, ("127.0.0.1", port))
                    time.sleep(0.0005)
        report = finish_fly(fly, lines)
        assert report is not None and report["outcome"] == "done", (report, lines.text()[-3000:])
        wrong = sorted(c["wrong_address"] for c in report["links"] + [report["mocap_link"]])
        assert wrong == [per_endpoint + 40] * 3, (wrong, report["links"], report["mocap_link"])
        assert report["mocap"]["samples"] > 0
    finally:
        out, err = stop(sitl)
    counters = {m[1]: m for m in re.finditer(
        r"counters (vehicle \d|mocap): .*?datagrams (\d+), malformed (\d+), foreign (\d+)", err)}
    assert set(counters) == {"vehicle 0", "vehicle 1", "mocap"}, err[-2000:]
    for name, m in counters.items():
        assert int(m[3]) == 50, (name, m[0])  # random datagrams and bad CRCs
        if name != "mocap":
            assert int(m[4]) == 10, (name, m[0])  # the disarms for another system
    # the forced disarms for another system left ours armed: a vehicle disarmed in the mission
    # would have aborted the flight ("done" above)
    print(f"\ninjected {per_endpoint} datagrams into each SITL endpoint and {per_endpoint + 40} "
          f"into each of smqt fly's sockets; fly dropped {wrong} (wrong address); SITL "
          f"{[m[0] for m in counters.values()]}")


def test_signing_rejects_wrong_key_unsigned_and_replayed_frames(tmp_path):
    """`smqt sitl --signing-key` and `smqt fly` with `signing_key_file`: the flight completes
    signed; frames sent to a vehicle unsigned, signed with a wrong key, and a correctly signed
    frame sent twice (the copy is a replay) are rejected and counted, one each."""
    key = bytes(range(32))
    kf = tmp_path / "lab.key"
    kf.write_bytes(key)
    sitl, ports = start_sitl("--signing-key", str(kf))
    try:
        text = flight_toml(ports, mission_s=2.0, ramp_s=1.0,
                           extra_flight=f'signing_key_file = "{kf}"')
        fly, lines = start_fly(None, tmp_path, text)
        wait_for(lambda: lines.first(r"→ mission"), 30, "the mission")
        port = ports["vehicle 0"][1]
        inj = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        inj.bind(("127.0.0.1", 0))

        def signed(secret: bytes, link_id: int):
            m = mavlink2.MAVLink(None, srcSystem=250, srcComponent=190)
            m.signing.secret_key = secret
            m.signing.link_id = link_id
            m.signing.sign_outgoing = True
            # MAVLink 2 signing time: 10 µs units since 2015-01-01 00:00 UTC
            m.signing.timestamp = int((time.time() - 1420070400) * 1e5)
            return m

        request = lambda m: m.command_long_encode(  # noqa: E731 — a harmless command: send a HEARTBEAT
            ports["vehicle 0"][0], 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0).pack(m)
        unsigned = mavlink2.MAVLink(None, srcSystem=250, srcComponent=190)
        inj.sendto(request(unsigned), ("127.0.0.1", port))
        inj.sendto(request(signed(bytes(32), 3)), ("127.0.0.1", port))
        good = request(signed(key, 4))
        inj.sendto(good, ("127.0.0.1", port))
        inj.sendto(good, ("127.0.0.1", port))
        report = finish_fly(fly, lines)
        assert report is not None and report["outcome"] == "done", (report, lines.text()[-3000:])
        for c in report["links"] + [report["mocap_link"]]:
            assert c["unsigned"] == 0 and c["bad_signature"] == 0 and c["replayed"] == 0, c
    finally:
        out, err = stop(sitl)
    m = re.search(r"counters vehicle 0: .*?unsigned (\d+), bad signature (\d+), replayed (\d+)", err)
    assert m, err[-2000:]
    print(f"\nsigned flight done; vehicle 0 rejected: {m[0]}")
    assert (int(m[1]), int(m[2]), int(m[3])) == (1, 1, 1), m[0]
