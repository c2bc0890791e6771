#!/usr/bin/env bash
# Fly the Fig. 5 rectangle with two real ArduCopter SITLs on smqt's physics through smqt fly
# (docs/ARDUPILOT_SITL.md, "Real ArduCopter firmware"). Your own `arducopter` SITL build: smqt
# ships no ArduPilot code, binary or build recipe. Loopback only; ports 5760/5770 (SERIAL0),
# 9002/9012 (physics) and 14602 (mocap) must be free.
#
#   scripts/ardupilot/fly.sh ARDUCOPTER OUT_DIR [--law paper|robust] [--defaults FILE]
#                            [--kill-at S] [--home LAT,LON,ALT,HDG] [--boot S]
#
# --law robust flies the scenario with [controller.robust] (docs/ROBUST.md); --defaults replaces
# scripts/ardupilot/lab.parm (e.g. an empty file: ArduPilot's default tuning); --kill-at S kills
# instance 1 (SIGKILL) S seconds after smqt fly starts. Prints the outcome, the mission tip RMS,
# the setpoint rate, the late ticks, the lock-step real-time factor and each vehicle's thrust
# pointing delay. Needs SMQT (default target/release/smqt) and PYTHON with mcap-protobuf-support
# (default .venv/bin/python).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd); root=$(cd "$here/../.." && pwd)
[ $# -ge 2 ] || { sed -n 2,16p "$0"; exit 2; }
bin=$1; out=$2; shift 2
law=paper; defaults=$here/lab.parm; kill_at=; home=-35.363261,149.165230,584,0; boot=45
while [ $# -gt 0 ]; do
  case $1 in
    --law) law=$2; shift 2 ;;
    --defaults) defaults=$2; shift 2 ;;
    --kill-at) kill_at=$2; shift 2 ;;
    --home) home=$2; shift 2 ;;
    --boot) boot=$2; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
SMQT=${SMQT:-$root/target/release/smqt}; PYTHON=${PYTHON:-$root/.venv/bin/python}
[ -x "$bin" ] || { echo "$bin: not an executable" >&2; exit 2; }
case $law in paper|robust) ;; *) echo "--law paper|robust" >&2; exit 2 ;; esac
mkdir -p "$out"; out=$(cd "$out" && pwd)
flight=$out/flight.toml
if [ "$law" = robust ]; then
  "$SMQT" scenarios --toml s2qt-rectangle |
    sed 's/^name = "s2qt-rectangle"/name = "s2qt-rectangle-robust"/;
         s/^\[controller.gains\]/[controller.robust]\npredict = true\nobserver_gain = 5.0\n\n[controller.gains]/' \
    > "$out/scenario.toml"
  sed "s|^builtin = \"s2qt-rectangle\"|file = \"$out/scenario.toml\"|" "$here/flight.toml" > "$flight"
else
  cp "$here/flight.toml" "$flight"
fi
"$SMQT" fly --check "$flight" > /dev/null
# the tool's lowest reference point is 0.3 m below its start: the ground 0.35 m below
"$SMQT" sitl --builtin s2qt-rectangle --physics ardupilot-json --ardupilot-bin "$bin" \
  --defaults "$defaults" --ardupilot-dir "$out/instances" --home="$home" --ground-depth 0.35 \
  --duration 600 --idle-timeout 60 > "$out/sitl.out" 2> "$out/sitl.err" &
sitl=$!
trap 'kill -INT $sitl 2>/dev/null || true; wait $sitl 2>/dev/null || true' EXIT
sleep "$boot"   # the instances boot, their EKFs settle, while the tool stands
"$SMQT" fly "$flight" -o "$out/fly.mcap" --json > "$out/fly.json" 2> "$out/fly.err" &
fly=$!
if [ -n "$kill_at" ]; then
  sleep "$kill_at"
  pid=$(pgrep -f -- "-I 1 .*$out/instances/" | head -1)
  kill -9 "$pid" && echo "killed instance 1 (pid $pid) ${kill_at} s after smqt fly started"
fi
rc=0; wait $fly || rc=$?
sleep 5
kill -INT $sitl; wait $sitl || true; trap - EXIT
"$PYTHON" - "$out" "$rc" <<'PY'
import json, re, sys
out, rc = sys.argv[1], sys.argv[2]
r = json.load(open(f"{out}/fly.json"))
rtf = re.findall(r"real-time factor ([\d.]+) \(physics", open(f"{out}/sitl.err").read())
print(f"smqt fly exit {rc}: {r['outcome']}{' (' + r['abort_reason'] + ')' if r.get('abort_reason') else ''}; "
      f"mission tip RMS {r['mission_tip_rms'] * 1e3:.2f} mm, max {r['mission_tip_max'] * 1e3:.2f} mm; "
      f"setpoints {r['rate_hz']:.1f} Hz, late ticks {r['late_ticks']}; lock-step real-time factor "
      f"{rtf[-1] if rtf else '?'}")
for t in r["transitions"]:
    print(f"  t = {t['t']:7.3f} s  {t['from']} -> {t['to']}: {t['reason']}")
PY
# the pointing over the mission (4.3-24.2 s of the log) of a flight that completed
[ "$rc" != 0 ] || "$PYTHON" "$here/pointing.py" "$out/fly.mcap" 4.3 24.2
