"""`smqt fly` against `smqt sitl` over the other link forms (crates/smqt-mavlink/src/link/url.rs):
`tcp://` to the SITL's TCP servers (`--tcp-base-port`, ArduPilot SITL's 5760 + 10 i), and
`udpin://` with the SITL sending to the ground's ports (`--target-base`, PX4 SITL's 14540 + i).
A short s2qt-rectangle flight each (0.5-s ramps, 2-s mission) must end `done`, with the
tool's measured tip within the scenario's 1 cm, and every frame on the links checked
(the report's counters). And a TCP connection closed mid-flight (a relay between `smqt fly` and
one SITL vehicle that hangs up) is a link loss: the flight aborts on the link timeout and says
why."""

from __future__ import annotations

import json
import select
import socket
import subprocess
import threading
import time

from sitl_fleet import StderrLines, flight_toml, smqt_bin, start_sitl, stop

SHORT = dict(rate_hz=200.0, ramp_s=0.5, mission_s=2.0)


def fly(tmp_path, text: str) -> tuple[dict, str]:
    f = tmp_path / "flight.toml"
    f.write_text(text)
    p = subprocess.run([smqt_bin(), "fly", str(f), "--no-log", "--json"], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 0, (p.stdout, p.stderr)
    report = json.loads(p.stdout)
    assert report["outcome"] == "done", report
    # the scenario's criterion on the measured tip (the mission's RMS, m)
    assert report["mission_tip_rms"] < 0.01, report["mission_tip_rms"]
    return report, p.stderr


def free_udp_base(count: int) -> int:
    """A port P with P..P+count-1 free on 127.0.0.1 (tried, then released: a short race)."""
    for _ in range(50):
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind(("127.0.0.1", 0))
        base = probe.getsockname()[1]
        probe.close()
        if base + count > 65535:
            continue
        held = []
        try:
            for k in range(count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                held.append(s)
                s.bind(("127.0.0.1", base + k))
            return base
        except OSError:
            continue
        finally:
            for s in held:
                s.close()
    raise RuntimeError("no free UDP port range")


def test_fly_over_tcp_to_the_sitl_tcp_servers(tmp_path):
    sitl, ports = start_sitl("--tcp-base-port", "0")
    try:
        tcp = sitl.tcp_ports
        assert set(tcp) == set(ports), (tcp, ports)
        text = flight_toml(ports, **SHORT)
        for name, (_, udp_port) in ports.items():
            text = text.replace(f"udp://127.0.0.1:{udp_port}\"", f"tcp://127.0.0.1:{tcp[name]}\"")
        assert "udp://" not in text
        report, err = fly(tmp_path, text)
        assert "locked in" not in err, err
        for c in report["links"] + [report["mocap_link"]]:
            assert c["accepted"] > 0 and c["sent"] > 0, c
            assert c["send_errors"] == 0 and c["no_peer"] == 0, c
            # a TCP stream has no other address, and every frame arrived whole
            assert c["wrong_address"] == 0 and c["malformed"] == 0 and c["crc_error"] == 0, c
        print(f"tcp: measured tip RMS {report['mission_tip_rms'] * 1e3:.2f} mm, {report['rate_hz']:.1f} Hz, "
              f"frames accepted {[c['accepted'] for c in report['links']]}")
    finally:
        stop(sitl)


def test_fly_over_udpin_with_the_sitl_sending_to_it(tmp_path):
    """Signed both ways (`--signing-key`, `signing_key_file`): the lock is taken by a signed
    frame, as on a lab's network."""
    # vehicle i (and the mocap, i = N) sends to base + i, where smqt fly listens
    base = free_udp_base(3)
    kf = tmp_path / "lab.key"
    kf.write_bytes(bytes(range(32)))
    sitl, ports = start_sitl("--target-base", f"127.0.0.1:{base}", "--signing-key", str(kf))
    try:
        text = flight_toml(ports, **SHORT, extra_flight=f'signing_key_file = "{kf}"')
        names = sorted(n for n in ports if n.startswith("vehicle")) + ["mocap"]
        for k, name in enumerate(names):
            text = text.replace(f"udp://127.0.0.1:{ports[name][1]}\"", f"udpin://127.0.0.1:{base + k}\"")
        assert "udp://" not in text
        report, err = fly(tmp_path, text)
        # each link says once which SITL endpoint it locked in
        for name, k in zip(names, range(len(names))):
            who = "mocap" if name == "mocap" else name
            line = f"{who}: udpin://127.0.0.1:{base + k} locked in its peer 127.0.0.1:{ports[name][1]}"
            assert err.count(line) == 1, (line, err)
        for c in report["links"] + [report["mocap_link"]]:
            assert c["accepted"] > 0 and c["sent"] > 0, c
            assert c["send_errors"] == 0 and c["malformed"] == 0, c
            # one SITL endpoint per port: no second sender; every frame signed with the key
            assert c["wrong_address"] == 0, c
            assert c["unsigned"] == c["bad_signature"] == c["replayed"] == 0, c
        print(f"udpin: measured tip RMS {report['mission_tip_rms'] * 1e3:.2f} mm, {report['rate_hz']:.1f} Hz, "
              f"frames held before the lock {[c['no_peer'] for c in report['links']]}")
    finally:
        stop(sitl)


class TcpRelay(threading.Thread):
    """Listens on a free loopback port and relays one client to `upstream` both ways, until
    `cut()` closes both sides or `limit_s` passes (bounded)."""

    def __init__(self, upstream: int, limit_s: float = 60.0):
        super().__init__(daemon=True)
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.upstream = upstream
        self.limit_s = limit_s
        self.stop = threading.Event()
        self.bytes = 0

    def cut(self):
        self.stop.set()

    def run(self):
        self.listener.settimeout(self.limit_s)
        client, _ = self.listener.accept()
        server = socket.create_connection(("127.0.0.1", self.upstream), timeout=3)
        end = time.monotonic() + self.limit_s
        pair = {client: server, server: client}
        while not self.stop.is_set() and time.monotonic() < end:
            ready, _, _ = select.select(list(pair), [], [], 0.01)
            for s in ready:
                data = s.recv(65536)
                if not data:
                    self.stop.set()
                    break
                pair[s].sendall(data)
                self.bytes += len(data)
        client.close()
        server.close()
        self.listener.close()


def test_a_tcp_link_closed_mid_flight_is_a_link_loss(tmp_path):
    sitl, ports = start_sitl("--tcp-base-port", "0")
    relay = TcpRelay(sitl.tcp_ports["vehicle 1"])
    relay.start()
    try:
        text = flight_toml(ports, rate_hz=200.0, ramp_s=0.5, mission_s=20.0)
        text = text.replace(f"udp://127.0.0.1:{ports['vehicle 1'][1]}\"", f"tcp://127.0.0.1:{relay.port}\"")
        f = tmp_path / "flight.toml"
        f.write_text(text)
        proc = subprocess.Popen([smqt_bin(), "fly", str(f), "--no-log", "--json"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        lines = StderrLines(proc)
        lines.start()
        deadline = time.monotonic() + 30
        while lines.first(r"→ mission") is None and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert lines.first(r"→ mission") is not None, lines.text()
        time.sleep(0.5)
        cut = time.monotonic()
        relay.cut()
        out = proc.stdout.read() if proc.wait(timeout=60) is not None else ""
        lines.join(timeout=5)
        assert proc.returncode == 3, (out, lines.text())
        report = json.loads(out)
        assert report["outcome"] == "aborted", report
        # vehicle 1's stream stops with its connection: the link timeout (0.5 s) aborts
        assert "vehicle 1: link silent" in report["abort_reason"], report["abort_reason"]
        abort = lines.first(r"→ abort")
        assert abort is not None and 0.3 <= abort - cut <= 1.0, (abort and abort - cut)
        # and the loss itself is printed with its cause, once
        lost = [l for _, l in lines.lines if "connection lost" in l]
        assert len(lost) == 1 and "vehicle 1" in lost[0] and "tcp://" in lost[0], lines.text()
        print(f"cut -> abort {abort - cut:.3f} s; {lost[0]}; {report['abort_reason']}")
    finally:
        relay.cut()
        stop(sitl)
