name: replay-vcan0-capture
description: >
  Replays BRAKE_DEMAND frames captured with `candump -L` on vcan0 (the
  SocketCAN test session in a virtme-ng guest: 40 frames at full pedal, 40
  released, 40 at full pedal, then silence; one cansend per frame, about
  0.27 s apart). Frames, counters and CRCs are the recorded ones; the ECU runs
  with the session's 1500 ms demand timeout, so the pressures follow the
  recorded pedal (the second application a little lower: the reservoirs are
  not refilled) and the final silence releases the brakes.
duration_s: 36.0
demand:
  timeout_ms: 1500
  candump: data/vcan0_demand.log
expect:
  - {id: applied, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], min: 700, during: [2.0, 10.0]}
  - {id: released, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], max: 5, during: [14.0, 21.0]}
  - {id: applied-again, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], min: 680, during: [25.0, 31.0]}
  - {id: timeout-releases-at-the-end, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], max: 5, at: 36.0}
  - {id: every-recorded-frame-accepted, kind: status, signal: RejectedJumped, equals: 0}
