#!/usr/bin/env python3
"""A stand-in for ArduCopter's SITL binary on the JSON physics interface, for the launcher's
tests and the real-time-factor measurement (docs/ARDUPILOT_SITL.md). Written from the
interface's description (ArduPilot's libraries/SITL/examples/JSON/readme.md), not ArduPilot
code; it only does what the physics side sees of a SITL:

- reads the command line `smqt sitl --ardupilot-bin` gives it (`-I i`, `--sim-port-out P`,
  `--sysid`, `--defaults`, ...) and records it in ./argv.txt (one argument per line) and its
  pid in ./pid.txt (it runs in its instance directory);
- ignores SIGTERM, as SITL does while it waits for physics (the launcher must kill it);
- sends 16-channel servo packets (magic 18458, frame rate 1200 Hz, frame count from 0) from
  its own UDP port to 127.0.0.1:P, waits for each reply, resends the same frame after a second
  without one, and checks that every reply is one JSON object between two line ends with the
  readme's keys and a timestamp that grows by 1/rate;
- its motors: idle (1000 us) for the first 0.5 s, then open-loop hover: the PWM ArduCopter's
  output stage gives the hover thrust fraction MOT_THST_HOVER on the curve of the defaults
  files (MOT_PWM_MIN/MAX, MOT_SPIN_MIN/MAX, MOT_THST_EXPO; AP_MotorsMulticopter's published
  formulas), divided by the air density ratio at --home's altitude as ArduCopter's motors
  compensate it (fake_atmosphere.py), so that the physics lifts off and flies (no attitude
  control: it drifts).
"""
import json
import os
import signal
import socket
import struct
import sys

from fake_atmosphere import density_ratio, home_altitude

RATE = 1200


def params(argv):
    """The NAME VALUE lines of the --defaults files (later files win)."""
    out = {}
    for k, a in enumerate(argv):
        if a == "--defaults":
            for path in argv[k + 1].split(","):
                with open(path) as f:
                    for line in f:
                        w = line.split()
                        if len(w) >= 2 and not w[0].startswith("#"):
                            out[w[0]] = float(w[1])
    return out


def hover_pwm(p, sigma):
    """ArduCopter's PWM for the thrust fraction MOT_THST_HOVER in air of density ratio sigma
    (no battery scaling)."""
    f = min(p.get("MOT_THST_HOVER", 0.35) / sigma, 1.0)
    e = p.get("MOT_THST_EXPO", 0.65)
    x = ((e - 1.0) + ((1.0 - e) ** 2 + 4.0 * e * f) ** 0.5) / (2.0 * e)
    a = p.get("MOT_SPIN_MIN", 0.15) + (p.get("MOT_SPIN_MAX", 0.95) - p.get("MOT_SPIN_MIN", 0.15)) * x
    lo, hi = p.get("MOT_PWM_MIN", 1000.0), p.get("MOT_PWM_MAX", 2000.0)
    return int(round(lo + (hi - lo) * a))


def main(argv):
    with open("argv.txt", "w") as f:
        f.write("\n".join(argv) + "\n")
    with open("pid.txt", "w") as f:
        f.write(str(os.getpid()))
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    port = 9002
    instance = 0
    for k, a in enumerate(argv):
        if a == "-I":
            instance = int(argv[k + 1])
            port = 9002 + 10 * instance
    for k, a in enumerate(argv):
        if a == "--sim-port-out":
            port = int(argv[k + 1])
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(1.0)
    hover = hover_pwm(params(argv), density_ratio(home_altitude(argv)))
    frame = 0
    last_t = None
    while True:
        motor = 1000 if frame < RATE // 2 else hover
        packet = struct.pack("<HHI16H", 18458, RATE, frame, *([motor] * 4 + [1500] * 12))
        sock.sendto(packet, ("127.0.0.1", port))
        try:
            data, _ = sock.recvfrom(4096)
        except socket.timeout:
            continue  # resend the same frame, as SITL does
        text = data.decode()
        if not (text.startswith("\n") and text.endswith("\n")):
            sys.exit("reply not framed by line ends: %r" % text)
        j = json.loads(text.strip())
        for key in ("timestamp", "position", "velocity", "quaternion"):
            if key not in j:
                sys.exit("reply without %s: %r" % (key, text))
        if "gyro" not in j["imu"] or "accel_body" not in j["imu"]:
            sys.exit("reply without imu.gyro / imu.accel_body: %r" % text)
        t = j["timestamp"]
        if last_t is not None and t >= last_t and abs(t - last_t - 1.0 / RATE) > 1e-9:
            sys.exit("timestamp %r after %r: not one step of 1/%d s" % (t, last_t, RATE))
        last_t = t  # (a timestamp that went back is a physics reset)
        frame += 1


if __name__ == "__main__":
    main(sys.argv[1:])
