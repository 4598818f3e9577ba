name: demand-frames-lost
description: >
  BRAKE_DEMAND frames stop reaching the ECU at 2 s during a held full
  application (the tester keeps sending). After the 100 ms demand timeout the
  ECU applies its release policy: EMULATOR_STATUS reports the timeout and the
  chambers empty. When the frames come back at 4 s the ECU resynchronises and
  brakes again.
duration_s: 6.0
faults:
  - {id: demand-lost, kind: demand_loss, start: 2.0, end: 4.0}
demand:
  timeout_ms: 100
  policy: release
  breakpoints: "0:0,0.5:0,0.55:100"
expect:
  - {id: braking-before, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], min: 700, during: [1.5, 2.0]}
  - {id: timeout-reported, kind: status, signal: DemandState, equals: 2, during: [2.3, 4.0]}
  - {id: released-by-policy, kind: reaches, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], value: 34.5, direction: falling, after: fault:demand-lost, within: 0.8}
  - {id: brakes-again, kind: reaches, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], value: 600, after: fault_end:demand-lost, within: 0.6}
