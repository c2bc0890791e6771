"""Thrust pointing of a `smqt fly` log (scripts/ardupilot/fly.sh): per quadrotor, the angle between
the commanded Gamma_i and the flown thrust axis R0^T R_i e3 (tool frame, `/telemetry/quads`) over
[T0, T1] s of the log (ticks with |Gamma_i| > 1 N), and the delay that best aligns the flown axis
with the commanded one (searched in whole log ticks up to 60).

    pointing.py FLY.mcap T0 [T1]
"""
import sys

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def angle_deg(u, v):
    return np.degrees(np.arccos(np.clip((u * v).sum(1), -1.0, 1.0)))


def main(path, t0, t1):
    reader = make_reader(open(path, "rb"), decoder_factories=[DecoderFactory()])
    t, gamma, axis = [], [], []
    for _, _, _, m in reader.iter_decoded_messages(topics=["/telemetry/quads"]):
        t.append(m.t)
        gamma.append([list(q.gamma_tool) for q in m.quads])
        axis.append([list(q.thrust_axis_tool) for q in m.quads])
    t, gamma, axis = np.array(t), np.array(gamma), np.array(axis)
    sel = (t >= t[0] + t0) & (t <= t[0] + t1)
    dt = np.median(np.diff(t[sel]))
    for i in range(gamma.shape[1]):
        g, a = gamma[sel, i], axis[sel, i]
        ok = np.linalg.norm(g, axis=1) > 1.0
        g = g[ok] / np.linalg.norm(g[ok], axis=1, keepdims=True)
        a = a[ok]
        err = angle_deg(g, a)
        rms, k = min((np.sqrt(np.mean(angle_deg(g[: len(g) - k], a[k:]) ** 2)), k) for k in range(60))
        print(f"quad {i}: pointing error RMS {np.sqrt(np.mean(err ** 2)):.2f} deg, max {err.max():.2f} deg; "
              f"best delay {k * dt * 1e3:.0f} ms leaves {rms:.2f} deg RMS")


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]), float(sys.argv[3]) if len(sys.argv) > 3 else 1e9)
