#!/bin/sh
# The SocketCAN session of tests/test_vcan.py: runs on a host with vcan0 or as the
# init job of a virtme-ng guest. Drives the emulator on vcan0 with can-utils and
# records everything in OUT; the assertions are made by pytest from those files.
#
#   sh tests/vcan_session.sh OUT      (OUT/config.sh and the frame lists written by the harness)
#
# Run A: emulator started, demand frames sent one cansend per frame (apply, release,
# apply then silence for the timeout), then one EMULATOR_CONTROL frame that injects a
# sensor fault; captured with candump -L, decoded live by
# `candump -L vcan0 | python -m cantools decode`. Run B: a fresh emulator, the
# BRAKE_DEMAND frames recorded in run A replayed with canplayer -I.
set -eu
OUT=$1
. "$OUT/config.sh"  # PYTHON, DBC, PACE_S, TIMEOUT_MS, SILENCE_S, START_LIMIT_S, DECODE_FRAMES, DEMAND_FILTER
# candump drops frames when it falls behind (the socket buffer fills): give it room.
RCVBUF=8388608

note() { echo "$(date +%s.%N) $*" >>"$OUT/session.txt"; }
fail() { note "FAILED: $*"; echo "vcan session failed: $*" >&2; exit 1; }

start_emulator() {  # $1: run name; the emulator's output in OUT/$1_emulator.txt
  "$PYTHON" -m emulator run --interface socketcan --channel vcan0 --allow-control \
    --timeout-ms "$TIMEOUT_MS" --timeout-policy release >"$OUT/$1_emulator.txt" 2>&1 &
  EMU_PID=$!
  waited=0
  until grep -q "^emulator on" "$OUT/$1_emulator.txt"; do
    kill -0 "$EMU_PID" 2>/dev/null || fail "emulator of run $1 exited: $(tail -n 3 "$OUT/$1_emulator.txt")"
    [ "$waited" -lt "$START_LIMIT_S" ] || fail "emulator of run $1 not on the bus after $START_LIMIT_S s"
    sleep 1
    waited=$((waited + 1))
  done
  note "run $1: emulator on the bus after ${waited} s"
}

stop_emulator() {
  kill -INT "$EMU_PID"
  wait "$EMU_PID" || fail "emulator exited with status $? on SIGINT"
}

send_frames() {  # $1: file of cansend frames, one per line, sent PACE_S apart
  note "sending $1"
  while read -r frame; do
    cansend vcan0 "$frame"
    sleep "$PACE_S"
  done <"$OUT/$1"
  note "sent $1"
}

if ! ip link show vcan0 >/dev/null 2>&1; then
  modprobe vcan
  ip link add dev vcan0 type vcan
fi
ip link set up vcan0
note "vcan0 up: $(uname -r)"

# Run A -------------------------------------------------------------------------
candump -L -r $RCVBUF vcan0 >"$OUT/a_all.log" &
DUMP_ALL=$!
candump -L -r $RCVBUF "vcan0,$DEMAND_FILTER" >"$OUT/a_demand.log" &
DUMP_DEMAND=$!
candump -L -r $RCVBUF -n "$DECODE_FRAMES" vcan0 | "$PYTHON" -m cantools decode --single-line "$DBC" >"$OUT/a_decoded.txt" &
DECODE=$!
start_emulator a
sleep 1
send_frames apply.txt
send_frames release.txt
sleep 1
send_frames apply_then_silence.txt
note "silence"
sleep "$SILENCE_S"
send_frames control.txt  # one EMULATOR_CONTROL frame: a fault injected at run time
sleep 2
stop_emulator
note "run A stopped"
wait "$DECODE" || fail "candump | cantools decode exited with status $?"
kill "$DUMP_ALL" "$DUMP_DEMAND"
wait "$DUMP_ALL" "$DUMP_DEMAND" 2>/dev/null || true

# Run B -------------------------------------------------------------------------
candump -L -r $RCVBUF vcan0 >"$OUT/b_all.log" &
DUMP_ALL=$!
start_emulator b
sleep 1
note "replaying"
canplayer -I "$OUT/a_demand.log"
note "replayed"
sleep "$SILENCE_S"
stop_emulator
kill "$DUMP_ALL"
wait "$DUMP_ALL" 2>/dev/null || true
note "done"
echo ok >"$OUT/status"
