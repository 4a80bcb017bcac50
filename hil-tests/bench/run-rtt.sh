#!/usr/bin/env bash
# Round trip host -> firmware -> host per tick over vcan, recd (Rust) and python-can, against the
# same `recd firmware` process in the same guest boot; and the lockstep real-time factor over vcan
# against the loopback bus. Run it with the guest runner:
#     pip install python-can && cargo build --release -p host
#     hil-tests/guest-run hil-tests/bench/run-rtt.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
R=target/release/recd
TICKS=${TICKS:-5000}
secs=$(python3 -c "print($TICKS/1000)")
# The recd host runs lockstep on the simulation clock: the firmware needs no flags.
$R firmware --bus vcan0 > /dev/null 2>&1 &
FW=$!
sleep 0.5
rust=$($R sim --bus vcan0 --firmware external --duration "$secs" --json | python3 -c 'import json,sys; d=json.load(sys.stdin); print(json.dumps({"p50": d["round_trip_us"]["p50"], "p99": d["round_trip_us"]["p99"], "max": d["round_trip_us"]["max"], "rtf": d["realtime_factor"], "missed": d["missed_commands"]}))')
kill -TERM $FW; wait $FW || true
# The python-can host sends no clock: the firmware ticks on its samples, with a long own-clock
# fallback so that the guest's stalls do not trip its sensor timeout.
$R firmware --bus vcan0 --sample-timeout-ms 1000 > /dev/null 2>&1 &
FW=$!
sleep 0.5
py=$(python3 hil-tests/bench/rtt.py vcan0 "$TICKS")
kill -TERM $FW; wait $FW || true
loop=$($R sim --duration "$secs" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["realtime_factor"])')
internal=$($R sim --bus vcan0 --duration "$secs" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["realtime_factor"])')
python3 - "$rust" "$py" "$loop" "$internal" <<'PY'
import json, sys
rust, py = json.loads(sys.argv[1]), json.loads(sys.argv[2])
loop, internal = float(sys.argv[3]), float(sys.argv[4])
print(f"round trip per tick, us   recd (Rust host)   python-can host   ratio python/rust")
for k in ("p50", "p99", "max"):
    print(f"  {k:<4}                   {rust[k]:>10.1f}        {py[k]:>10.1f}        {py[k]/rust[k]:>6.2f}")
print(f"missed commands: rust {rust['missed']}, python {py['missed']}")
print(f"lockstep real-time factor: loopback {loop:.1f}, vcan internal {internal:.1f}, vcan external {rust['rtf']:.1f}"
      f" (loopback/vcan-external {loop/rust['rtf']:.0f}x)")
PY
