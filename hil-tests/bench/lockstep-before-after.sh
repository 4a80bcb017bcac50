#!/usr/bin/env bash
# Lockstep over vcan with the firmware in another process, two builds side by side in one guest
# boot: the real-time factor and the host's round trip per tick (p50/p99/max, µs), and whether
# the run gave the loopback results. Run it with the guest runner:
#     hil-tests/guest-run hil-tests/bench/lockstep-before-after.sh OLD_RECD NEW_RECD [SECONDS]
# OLD_FW_ARGS / OLD_SIM_ARGS: options the old build needs (it had no simulation clock: its
# firmware process fell back to its own clock after --sample-timeout-ms, and its host waited
# --command-wait-ms for each command), e.g. "--sample-timeout-ms 1000" and "--command-wait-ms 2000".
set -euo pipefail
old=$1 new=$2 secs=${3:-20}
run() { # recd fw_args sim_args
  local r=$1
  # shellcheck disable=SC2086
  $r firmware --bus vcan0 $2 > /dev/null 2>&1 &
  local fw=$!
  sleep 1
  # shellcheck disable=SC2086
  local v; v=$($r sim --bus vcan0 --firmware external --duration "$secs" $3 --json)
  kill -TERM $fw 2>/dev/null; wait $fw 2>/dev/null || true
  local l; l=$($r sim --duration "$secs" --json)
  python3 - "$v" "$l" <<'PY'
import json, sys
v, l = json.loads(sys.argv[1]), json.loads(sys.argv[2])
skip = {"wall_time_s", "realtime_factor", "bus", "round_trip_us", "missed_commands"}
same = all(v.get(k) == l.get(k) for k in l if k not in skip)
r = v["round_trip_us"]
print(f"  real-time factor {v['realtime_factor']:.2f}, round trip p50 {r['p50']:.0f} p99 {r['p99']:.0f} max {r['max']:.0f} us, "
      f"missed {v['missed_commands']}, rms piston speed {v['rms_piston_speed_mps']:.4f} m/s, loopback results: {'yes' if same else 'NO'}")
PY
}
for round in 1 2; do
  echo "round $round: old ($old)"
  run "$old" "${OLD_FW_ARGS:-}" "${OLD_SIM_ARGS:-}"
  echo "round $round: new ($new)"
  run "$new" "" ""
done
