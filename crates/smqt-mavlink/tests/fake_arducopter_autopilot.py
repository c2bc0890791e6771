#!/usr/bin/env python3
"""A fake ArduCopter SITL *autopilot* for closed-loop tests of `smqt sitl --physics
ardupilot-json` with `smqt fly` (docs/ARDUPILOT_SITL.md, "Closed loop with fake autopilots in
CI"). Written from the published interfaces only -- ArduPilot's JSON physics description
(libraries/SITL/examples/JSON/readme.md), MAVLink's common and ardupilotmega message and command
definitions, and ArduCopter's documented behaviour (its wiki: GUIDED_NOGPS, LAND, arming, the
land detector; the MOT_* parameter descriptions) -- not ArduPilot code.

Command line: the one `smqt sitl --ardupilot-bin` gives (`-I i`, `--sysid S`, `--speedup X`,
`--sim-address A`, `--sim-port-out P`, `--defaults F1,F2,...`, `--home LAT,LON,ALT,HDG` (its
altitude only); `--model` is read and ignored). It runs in its instance directory and writes there `argv.txt`, `pid.txt` and:
  - `mavlink.txt`: `tcp 127.0.0.1:PORT` (and `udp 127.0.0.1:PORT -> 127.0.0.1:GCS` with a ground port);
  - `stats.json` (rewritten every physics second): frames, resends, setpoints, attitude error, ...

JSON side (one loop, lock-step): a 16-channel servo packet (magic 18458, FRAME_RATE Hz, frame
count from 0) to A:P from its own UDP port, then it waits for the reply -- one JSON object
between line ends with the readme's keys -- and resends the same frame after 1 s without one
(as SITL does). The reply's `timestamp` is the clock; like SITL (`--speedup`), the loop paces
itself so that physics time runs at most `speedup` x wall time, serving MAVLink while it waits.

Attitude controller on PWM (per frame, from the reply's quaternion and gyro):
    e_R = 1/2 vee(R_d^T R - R^T R_d),   tau = J (-k_R e_R - k_w w) + w x J w        (FRD, N m)
with R_d the setpoint's attitude, the inertia-normalised gains k_R, k_w of the scenario's
[attitude] section (FAKE_ATT_KR = 800 1/s^2, FAKE_ATT_KW = 36 1/s by default) and the
quadrotor's inertia J (FAKE_IXX, FAKE_IYY, FAKE_IZZ, kg m^2). Why it is stable: per axis the
linearised loop is J th'' = tau lagged by the motors' first-order lag tau_m (the plant's
motor_time_constant) -> tau_m s^3 + s^2 + k_w s + k_R = 0, Routh-Hurwitz stable iff
k_w > tau_m k_R: 36 > 0.02 * 800 = 16 for the Hummingbird's 20 ms; the one-frame delay of the
lock-step (1/FRAME_RATE = 4 ms) adds to the lag (36 > 0.024 * 800 = 19.2). Without lag the
loop is w_n = sqrt(800) = 28.3 rad/s, zeta = 36 / (2 w_n) = 0.64.
Collective T = thrust x 4 FAKE_ROTOR_TMAX (SET_ATTITUDE_TARGET's thrust is T/T_max: GUID_OPTIONS
bit 3, ArduPilot linearises on board). The mixer inverts ArduCopter's quad-X (motor k on
output k: front right CCW, rear left CCW, front left CW, rear right CW; arm angles 45, -135,
-45, 135 deg): with s = L/sqrt(2) (L = FAKE_ARM, m) and c = FAKE_YAW_PER_THRUST (m),
    tau_x = -s(T0 - T1 - T2 + T3),  tau_y = s(T0 - T1 + T2 - T3),  tau_z = c(T0 + T1 - T2 - T3),
so T_k = T/4 - a_k tau_x/(4s) + b_k tau_y/(4s) + y_k tau_z/(4c), a = (1,-1,-1,1),
b = (1,-1,1,-1), y = (1,1,-1,-1); yaw gets only the headroom left by roll, pitch and the
collective (ArduPilot's yaw headroom priority), then each T_k is clamped to [0, T_max,rotor].
Thrust -> PWM: the inverse of the motors' curve f = (1-e)x + e x^2 (MOT_THST_EXPO e),
a = MOT_SPIN_MIN + (MOT_SPIN_MAX - MOT_SPIN_MIN) x, pwm = MOT_PWM_MIN + (MOT_PWM_MAX - MOT_PWM_MIN) a
(values of the --defaults files: the launcher's smqt.parm). Disarmed: MOT_PWM_MIN (motors stopped).
Air density, as ArduCopter compensates it on board (the motors' documented density compensation):
every rotor thrust is divided by sigma = rho/rho_0 of the standard atmosphere (ISO 2533
troposphere) at the vehicle's altitude, --home's altitude minus the reply's NED position down,
before the PWM map, so that the collective asked for is the collective delivered in thin air.

MAVLink side (system --sysid, component 1), on TCP 127.0.0.1:FAKE_TCP_PORT + 10 i (default 5760 +
10 i, real SITL's SERIAL0; FAKE_TCP_PORT 0: a free port) and, with FAKE_GCS_UDP > 0, on UDP
to 127.0.0.1:FAKE_GCS_UDP + i (a `udpin://` ground):
  - HEARTBEAT at 1 Hz: type QUADROTOR, autopilot ARDUPILOTMEGA, custom mode = the mode number
    (STABILIZE 0 at boot, LAND 9, GUIDED_NOGPS 20), base mode CUSTOM_MODE_ENABLED | STABILIZE
    (| GUIDED in GUIDED_NOGPS) | SAFETY_ARMED when armed;
  - COMMAND_LONG -> COMMAND_ACK on the link it came from: SET_MESSAGE_INTERVAL (ATTITUDE_QUATERNION's
    rate), DO_SET_MODE (0, 9, 20; another number UNSUPPORTED), NAV_LAND (LAND),
    COMPONENT_ARM_DISARM (arm refused, FAILED, in LAND: "LAND mode not armable"; a disarm refused,
    FAILED, while the land detector says flying, unless param2 = 21196);
  - ATTITUDE_QUATERNION at the asked rate from the reply's quaternion and gyro;
  - SET_ATTITUDE_TARGET kept in GUIDED_NOGPS only (dropped and counted otherwise), attitude and
    thrust used (a type mask ignoring either: dropped); a new mode forgets the setpoint (level, zero
    collective until one comes);
  - LAND: level at the current heading, a vertical-speed PI towards LAND_SPEED 0.5 m/s down around the
    hover thrust MOT_THST_HOVER x 4 T_max,rotor; disarm once landed;
  - land detector (armed): "landed" once the collective is below half the hover thrust and the
    vertical speed below 0.1 m/s for 1 s (LAND_DETECTOR_TRIGGER_SEC), "flying" as soon as the
    collective is above it; arming sets "landed".
Not modelled: RC, pre-arm checks, GUID_TIMEOUT, parameters over MAVLink, EKF, GPS.
"""
import json
import math
import os
import select
import signal
import socket
import struct
import sys
import time

from pymavlink.dialects.v20 import ardupilotmega as mav

from fake_atmosphere import density_ratio, home_altitude

# frames per physics second: 250 Hz, 4 ms = 4 of the scenario's 1-ms physics steps (the plant
# takes the fewest equal substeps no longer than its step; 400 Hz would take 3 of 0.83 ms, 20 % more
# plant work); fewer rounds than ArduCopter's 400-Hz loop keeps the N + 1 processes of a round
# within real time on a loaded machine (docs/ARDUPILOT_SITL.md)
FRAME_RATE = 250
STABILIZE, LAND, GUIDED_NOGPS = 0, 9, 20
FORCE = 21196
LAND_SPEED = 0.5  # m/s down (ArduCopter LAND_SPEED 50 cm/s)
LAND_KP, LAND_KI = 3.0, 3.0  # vertical-speed PI (1/s, 1/s^2) as a fraction of g
LAND_DETECT_S = 1.0
G = 9.80665



def params(argv):
    """The NAME VALUE lines of the --defaults files (later files win)."""
    out = {}
    for k, a in enumerate(argv):
        if a == "--defaults":
            for path in argv[k + 1].split(","):
                with open(path) as f:
                    for line in f:
                        w = line.replace(",", " ").split()
                        if len(w) >= 2 and not w[0].startswith("#"):
                            out[w[0]] = float(w[1])
    return out


def arg(argv, name, default):
    for k, a in enumerate(argv):
        if a == name and k + 1 < len(argv):
            return argv[k + 1]
    return default


def rot(q):
    """Rotation matrix (rows) of a unit quaternion [w, x, y, z] (body -> world)."""
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]


def yaw_only(q):
    """The level attitude [w, 0, 0, z] with q's heading."""
    w, x, y, z = q
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return [math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2)]


class Motors:
    """Thrust (N) <-> PWM (us) of ArduCopter's output stage (MOT_* of the defaults)."""

    def __init__(self, p):
        self.lo, self.hi = p.get("MOT_PWM_MIN", 1000.0), p.get("MOT_PWM_MAX", 2000.0)
        self.s0, self.s1 = p.get("MOT_SPIN_MIN", 0.15), p.get("MOT_SPIN_MAX", 0.95)
        self.e = p.get("MOT_THST_EXPO", 0.65)
        self.tmax = p["FAKE_ROTOR_TMAX"]

    def pwm(self, thrust):
        f = min(max(thrust / self.tmax, 0.0), 1.0)
        e = self.e
        x = f if e == 0 else ((e - 1.0) + math.sqrt((1.0 - e) ** 2 + 4.0 * e * f)) / (2.0 * e)
        a = self.s0 + (self.s1 - self.s0) * x
        return int(round(self.lo + (self.hi - self.lo) * a))


class Link:
    """One MAVLink channel: a TCP client or a UDP peer, with its own parser."""

    def __init__(self, sysid, send):
        self.m = mav.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.m.robust_parsing = True
        self.send_bytes = send

    def send(self, msg):
        try:
            self.send_bytes(msg.pack(self.m))
        except OSError:
            pass


class Autopilot:
    def __init__(self, argv):
        self.instance = int(arg(argv, "-I", "0"))
        self.sysid = int(arg(argv, "--sysid", str(1 + self.instance)))
        self.speedup = float(arg(argv, "--speedup", "1"))
        self.home_alt = home_altitude(argv)
        self.sim = (arg(argv, "--sim-address", "127.0.0.1"),
                    int(arg(argv, "--sim-port-out", str(9002 + 10 * self.instance))))
        p = params(argv)
        missing = [k for k in ("FAKE_IXX", "FAKE_IYY", "FAKE_IZZ", "FAKE_ARM", "FAKE_YAW_PER_THRUST",
                               "FAKE_ROTOR_TMAX") if k not in p]
        if missing:
            sys.exit(f"fake autopilot: the defaults files lack {', '.join(missing)}")
        self.J = [p["FAKE_IXX"], p["FAKE_IYY"], p["FAKE_IZZ"]]
        self.s = p["FAKE_ARM"] / math.sqrt(2.0)
        self.c = p["FAKE_YAW_PER_THRUST"]
        self.kr, self.kw = p.get("FAKE_ATT_KR", 800.0), p.get("FAKE_ATT_KW", 36.0)
        self.motors = Motors(p)
        self.t_max = 4.0 * self.motors.tmax
        self.t_hover = p.get("MOT_THST_HOVER", 0.35) * self.t_max
        # sockets
        self.phys = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.phys.bind(("127.0.0.1", 0))
        tcp_base = int(p.get("FAKE_TCP_PORT", 5760))
        self.tcp = socket.create_server(("127.0.0.1", tcp_base + 10 * self.instance if tcp_base else 0))
        self.tcp.setblocking(False)
        self.client = None
        self.client_link = None
        lines = [f"tcp 127.0.0.1:{self.tcp.getsockname()[1]}"]
        self.udp = None
        gcs = int(p.get("FAKE_GCS_UDP", 0))
        if gcs:
            self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.udp.bind(("127.0.0.1", 0))
            self.gcs = ("127.0.0.1", gcs + self.instance)
            self.udp_link = Link(self.sysid, lambda b: self.udp.sendto(b, self.gcs))
            lines.append(f"udp 127.0.0.1:{self.udp.getsockname()[1]} -> 127.0.0.1:{self.gcs[1]}")
        with open("mavlink.txt.tmp", "w") as f:
            f.write("\n".join(lines) + "\n")
        os.replace("mavlink.txt.tmp", "mavlink.txt")
        # state
        self.mode, self.armed, self.landed = STABILIZE, False, True
        self.setpoint = None  # (q, thrust fraction)
        self.low_since = None
        self.land_i = 0.0
        self.att_interval = None  # s
        self.next_att = 0.0
        self.next_hb = 0.0
        self.q = [1.0, 0.0, 0.0, 0.0]
        self.gyro = [0.0, 0.0, 0.0]
        self.vel = [0.0, 0.0, 0.0]
        self.down = 0.0  # NED position down (m from home)
        self.t = 0.0
        self.collective = 0.0
        self.stats = dict(frames=0, resends=0, setpoints=0, dropped_setpoints=0, commands=0,
                          attitude_sent=0, att_err_sq=0.0, att_err_n=0, att_err_max_deg=0.0,
                          late_frames=0, lag_s=0.0, lag_max_s=0.0, lag_max_at=0.0, lag_by_second=[], saturated=0, notes=[])
        self.next_stats = 1.0

    # -- MAVLink ---------------------------------------------------------------------------
    def links(self):
        out = []
        if self.client_link is not None:
            out.append(self.client_link)
        if self.udp is not None:
            out.append(self.udp_link)
        return out

    def note(self, text):
        self.stats["notes"].append(f"t {self.t:.3f}: {text}")

    def broadcast(self, msg):
        for link in self.links():
            link.send(msg)

    def heartbeat(self):
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.mode == GUIDED_NOGPS:
            base |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        status = mav.MAV_STATE_ACTIVE if self.armed else mav.MAV_STATE_STANDBY
        self.broadcast(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                     base, self.mode, status, 3))

    def attitude(self):
        w, x, y, z = self.q
        self.broadcast(mav.MAVLink_attitude_quaternion_message(int(self.t * 1e3) & 0xFFFFFFFF, w, x, y, z,
                                                               *self.gyro, [0.0, 0.0, 0.0, 0.0]))
        self.stats["attitude_sent"] += 1

    def for_us(self, ts, tc):
        return ts in (0, self.sysid) and tc in (0, 1)

    def on_message(self, link, m):
        t = m.get_type()
        if t == "SET_ATTITUDE_TARGET":
            if not self.for_us(m.target_system, m.target_component):
                return
            ignores = mav.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE | mav.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
            if self.mode != GUIDED_NOGPS or m.type_mask & ignores or not all(map(math.isfinite, m.q)):
                self.stats["dropped_setpoints"] += 1
                return
            self.setpoint = (list(m.q), min(max(m.thrust, 0.0), 1.0))
            self.stats["setpoints"] += 1
        elif t == "COMMAND_LONG":
            if not self.for_us(m.target_system, m.target_component):
                return
            self.stats["commands"] += 1
            result = self.on_command(m)
            link.send(mav.MAVLink_command_ack_message(m.command, result, 0, 0, m.get_srcSystem(),
                                                      m.get_srcComponent()))

    def set_mode(self, mode):
        if mode != self.mode:
            self.setpoint = None
            self.land_i = 0.0
            self.note(f"mode {mode}")
        self.mode = mode

    def on_command(self, m):
        c = m.command
        if c == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            if int(m.param1) != mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
                return mav.MAV_RESULT_UNSUPPORTED
            self.att_interval = None if m.param2 < 0 else (0.1 if m.param2 == 0 else m.param2 * 1e-6)
            return mav.MAV_RESULT_ACCEPTED
        if c == mav.MAV_CMD_DO_SET_MODE:
            mode = int(m.param2)
            if not int(m.param1) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED or mode not in (STABILIZE, LAND, GUIDED_NOGPS):
                return mav.MAV_RESULT_UNSUPPORTED
            self.set_mode(mode)
            return mav.MAV_RESULT_ACCEPTED
        if c == mav.MAV_CMD_NAV_LAND:
            self.set_mode(LAND)
            return mav.MAV_RESULT_ACCEPTED
        if c == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            if m.param1 > 0.5:
                if self.armed:
                    return mav.MAV_RESULT_ACCEPTED
                if self.mode == LAND:
                    self.note("arm refused: LAND mode not armable")
                    return mav.MAV_RESULT_FAILED
                self.armed, self.landed = True, True
                self.note("armed")
                return mav.MAV_RESULT_ACCEPTED
            if self.armed and not self.landed and int(m.param2) != FORCE:
                self.note("disarm refused: flying")
                return mav.MAV_RESULT_FAILED
            self.armed = False
            self.note("disarmed")
            return mav.MAV_RESULT_ACCEPTED
        return mav.MAV_RESULT_UNSUPPORTED

    def serve_mavlink(self, timeout, physics=True):
        """Reads every MAVLink socket (and a new TCP client) for up to `timeout` s; with `physics`,
        returns True as soon as the physics socket is readable."""
        rs = ([self.phys] if physics else []) + [self.tcp] + ([self.client] if self.client else []) + ([self.udp] if self.udp else [])
        ready, _, _ = select.select(rs, [], [], max(timeout, 0.0))
        for s in ready:
            if s is self.tcp:
                try:
                    c, _ = self.tcp.accept()
                except OSError:
                    continue
                c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                c.settimeout(0.05)
                if self.client:
                    self.client.close()
                self.client = c
                self.client_link = Link(self.sysid, c.sendall)
                self.note("tcp client connected")
            elif s is self.client:
                try:
                    data = s.recv(65536)
                except OSError:
                    data = b""
                if not data:
                    self.client.close()
                    self.client, self.client_link = None, None
                    self.note("tcp client closed")
                    continue
                for m in self.client_link.m.parse_buffer(data) or []:
                    self.on_message(self.client_link, m)
            elif s is self.udp:
                data, _ = self.udp.recvfrom(65536)
                for m in self.udp_link.m.parse_buffer(data) or []:
                    self.on_message(self.udp_link, m)
        return self.phys in ready

    # -- control ---------------------------------------------------------------------------
    def land_detector(self, dt):
        if not self.armed:
            return
        low = self.collective < 0.5 * self.t_hover
        if not low:
            self.low_since, self.landed = None, False
            return
        if abs(self.vel[2]) >= 0.1:
            self.low_since = None
            return
        if self.low_since is None:
            self.low_since = self.t
        if self.t - self.low_since >= LAND_DETECT_S and not self.landed:
            self.landed = True
            self.note("land detector: landed")
        if self.landed and self.mode == LAND:
            self.armed = False
            self.note("LAND: landed, disarmed")

    def demand(self, dt):
        """(desired attitude quaternion, collective N)."""
        if self.mode == GUIDED_NOGPS:
            if self.setpoint is None:
                return yaw_only(self.q), 0.0
            q, u = self.setpoint
            return q, u * self.t_max
        if self.mode == LAND:
            err = self.vel[2] - LAND_SPEED  # > 0: sinking faster than the land speed
            self.land_i = min(max(self.land_i + LAND_KI * err / G * dt, -1.0), 0.5)
            scale = min(max(1.0 + LAND_KP * err / G + self.land_i, 0.0), 1.5)
            return yaw_only(self.q), self.t_hover * scale
        return yaw_only(self.q), 0.0  # STABILIZE without RC: zero throttle

    def pwm(self, dt):
        if not self.armed:
            self.collective = 0.0
            return [int(self.motors.lo)] * 4
        qd, T = self.demand(dt)
        self.collective = T
        R, Rd, w = rot(self.q), rot(qd), self.gyro
        # M = Rd^T R - R^T Rd; e_R = vee(M) / 2
        RdtR = [[sum(Rd[k][i] * R[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
        e = [0.5 * (RdtR[2][1] - RdtR[1][2]), 0.5 * (RdtR[0][2] - RdtR[2][0]), 0.5 * (RdtR[1][0] - RdtR[0][1])]
        cos_err = max(-1.0, min(1.0, 0.5 * (RdtR[0][0] + RdtR[1][1] + RdtR[2][2] - 1.0)))
        err_deg = math.degrees(math.acos(cos_err))
        if self.mode == GUIDED_NOGPS and self.setpoint is not None:
            self.stats["att_err_sq"] += err_deg * err_deg
            self.stats["att_err_n"] += 1
            self.stats["att_err_max_deg"] = max(self.stats["att_err_max_deg"], err_deg)
        J = self.J
        Jw = [J[0] * w[0], J[1] * w[1], J[2] * w[2]]
        gyro_term = [w[1] * Jw[2] - w[2] * Jw[1], w[2] * Jw[0] - w[0] * Jw[2], w[0] * Jw[1] - w[1] * Jw[0]]
        tau = [J[k] * (-self.kr * e[k] - self.kw * w[k]) + gyro_term[k] for k in range(3)]
        a, b, y = (1, -1, -1, 1), (1, -1, 1, -1), (1, 1, -1, -1)
        base = [T / 4.0 - a[k] * tau[0] / (4 * self.s) + b[k] * tau[1] / (4 * self.s) for k in range(4)]
        # yaw only in the headroom roll, pitch and the collective leave
        yaw = tau[2] / (4 * self.c)
        tm = self.motors.tmax
        room = min(min(tm - t, t) for t in base)
        if room <= 0:
            yaw = 0.0
        elif abs(yaw) > room:
            yaw = math.copysign(room, yaw)
        thrusts = [base[k] + y[k] * yaw for k in range(4)]
        if any(t < 0 or t > tm for t in thrusts):
            self.stats["saturated"] += 1
        sigma = density_ratio(self.home_alt - self.down)
        return [self.motors.pwm(t / sigma) for t in thrusts]

    # -- main loop ---------------------------------------------------------------------------
    def run(self):
        frame = 0
        wall0 = None
        t0 = None
        last_t = None
        while True:
            pwm = self.pwm(1.0 / FRAME_RATE)
            packet = struct.pack("<HHI16H", 18458, FRAME_RATE, frame, *(pwm + [1500] * 12))
            self.phys.sendto(packet, self.sim)
            deadline = time.monotonic() + 1.0
            reply = None
            while reply is None:
                left = deadline - time.monotonic()
                if left <= 0:
                    self.stats["resends"] += 1
                    self.phys.sendto(packet, self.sim)
                    deadline = time.monotonic() + 1.0
                    continue
                if self.serve_mavlink(left):
                    data, _ = self.phys.recvfrom(65536)
                    text = data.decode()
                    parts = [p for p in text.split("\n") if p.strip()]
                    if parts:
                        reply = json.loads(parts[-1])
            frame += 1
            self.stats["frames"] += 1
            t = float(reply["timestamp"])
            dt = 1.0 / FRAME_RATE if last_t is None or t <= last_t else t - last_t
            if last_t is not None and t < last_t:
                wall0, t0 = None, None  # a physics reset
            last_t = t
            self.t = t
            self.q = [float(v) for v in reply["quaternion"]]
            self.gyro = [float(v) for v in reply["imu"]["gyro"]]
            self.vel = [float(v) for v in reply["velocity"]]
            self.down = float(reply["position"][2])
            self.land_detector(dt)
            if t >= self.next_hb:
                self.heartbeat()
                self.next_hb = t + 1.0
            if self.att_interval is not None and t >= self.next_att:
                self.attitude()
                self.next_att = max(self.next_att + self.att_interval, t)
            if t >= self.next_stats:
                self.stats["lag_by_second"].append(round(time.monotonic() - (wall0 + (t - t0) / self.speedup), 3)
                                                   if wall0 is not None else None)
                self.write_stats()
                self.next_stats = t + 1.0
            # pace: physics time at most speedup x wall time (SITL's sync_frame_time)
            now = time.monotonic()
            if wall0 is None:
                wall0, t0 = now, t
            target = wall0 + (t - t0) / self.speedup
            lag = now - target
            if lag > self.stats["lag_max_s"]:
                self.stats["lag_max_s"], self.stats["lag_max_at"] = lag, t
            self.stats["lag_s"] = lag
            if lag > 0.02:
                self.stats["late_frames"] += 1
            while now < target:
                self.serve_mavlink(target - now, physics=False)
                now = time.monotonic()

    def write_stats(self):
        s = dict(self.stats)
        s["t"] = self.t
        s["att_err_rms_deg"] = math.sqrt(s["att_err_sq"] / s["att_err_n"]) if s["att_err_n"] else None
        with open("stats.json.tmp", "w") as f:
            json.dump(s, f)
        os.replace("stats.json.tmp", "stats.json")


def main(argv):
    with open("argv.txt", "w") as f:
        f.write("\n".join(argv) + "\n")
    with open("pid.txt", "w") as f:
        f.write(str(os.getpid()))
    ap = Autopilot(argv)

    def on_term(*_):
        ap.write_stats()
        os._exit(0)

    signal.signal(signal.SIGTERM, on_term)
    ap.run()


if __name__ == "__main__":
    main(sys.argv[1:])
