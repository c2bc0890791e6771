#!/usr/bin/env bash
# Fly a built-in scenario (default the Fig. 5 rectangle) with one real ArduCopter SITL per
# quadrotor on smqt's physics through smqt fly (docs/ARDUPILOT_SITL.md, "Real ArduCopter
# firmware"). Your own `arducopter` SITL build: smqt ships no ArduPilot code, binary or build
# recipe. Loopback only; ports 5760 + 10 i (SERIAL0), 9002 + 10 i (physics) and 14600 + N
# (mocap) must be free.
#
#   scripts/ardupilot/fly.sh ARDUCOPTER OUT_DIR [--scenario NAME] [--mission S] [--ground-depth M]
#                            [--law paper|robust] [--defaults FILE] [--kill-at S]
#                            [--home LAT,LON,ALT,HDG] [--boot S]
#
# --scenario: s2qt-rectangle (default; mission 20 s, ground 0.35 m below the start: the
# rectangle's lowest point is 0.3 m down) or another built-in (give --mission and
# --ground-depth: the ground must lie below the mission's lowest tip). --law robust flies the
# scenario with [controller.robust] (docs/ROBUST.md); --defaults replaces
# scripts/ardupilot/lab.parm (e.g. an empty file: ArduPilot's default tuning); --kill-at S kills
# instance 1 (SIGKILL) S seconds after smqt fly starts. Prints the outcome, the mission tip RMS,
# the setpoint rate, the late ticks, the lock-step real-time factor and each vehicle's thrust
# pointing delay. Needs SMQT (default target/release/smqt) and PYTHON with mcap-protobuf-support
# (default .venv/bin/python).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd); root=$(cd "$here/../.." && pwd)
[ $# -ge 2 ] || { sed -n 2,23p "$0"; exit 2; }
bin=$1; out=$2; shift 2
law=paper; defaults=$here/lab.parm; kill_at=; home=-35.363261,149.165230,584,0; boot=45
scenario=s2qt-rectangle; mission=20; ground=0.35
while [ $# -gt 0 ]; do
  case $1 in
    --scenario) scenario=$2; shift 2 ;;
    --mission) mission=$2; shift 2 ;;
    --ground-depth) ground=$2; shift 2 ;;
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
n=$("$SMQT" scenarios | awk -v s="$scenario" '$1 == s { print $2 }')
[ -n "$n" ] || { echo "--scenario $scenario: not a built-in (smqt scenarios)" >&2; exit 2; }
"$SMQT" scenarios --toml "$scenario" > "$out/scenario.toml"
if [ "$law" = robust ]; then
  sed -i "s/^name = \"$scenario\"/name = \"$scenario-robust\"/;
          s/^\[controller.gains\]/[controller.robust]\npredict = true\nobserver_gain = 5.0\n\n[controller.gains]/" \
    "$out/scenario.toml"
fi
# the flight (docs/FLYING.md): the mocap at 14600 + N, vehicle i (system 1 + i) on SERIAL0
flight=$out/flight.toml
cat > "$flight" <<TOML
[flight]
rate_hz = 200.0
ramp_s = 2.0
mission_s = $mission
[scenario]
file = "$out/scenario.toml"
[mocap]
url = "udp://127.0.0.1:$((14600 + n))"
system_id = 200
[safety]
max_tip_error = 0.3
max_tilt_deg = 45
geofence_min = [-10, -10, -10]
geofence_max = [10, 10, 5]
TOML
for ((i = 0; i < n; i++)); do
  printf '\n[[vehicles]]\nsystem_id = %d\nurl = "tcp://127.0.0.1:%d"\nautopilot = "ardupilot"\nthrust_curve = { kind = "scenario" }\n' \
    $((1 + i)) $((5760 + 10 * i)) >> "$flight"
done
"$SMQT" fly --check "$flight" > /dev/null
"$SMQT" sitl "$out/scenario.toml" --physics ardupilot-json --ardupilot-bin "$bin" \
  --defaults "$defaults" --ardupilot-dir "$out/instances" --home="$home" --ground-depth "$ground" \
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
# the pointing over the mission (from the ramp-up's end, 4.3 s into the log) of a flight that completed
[ "$rc" != 0 ] || "$PYTHON" "$here/pointing.py" "$out/fly.mcap" 4.3 "$(awk -v m="$mission" 'BEGIN { print 4.2 + m }')"
