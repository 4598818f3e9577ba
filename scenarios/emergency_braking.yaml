name: emergency-braking
description: >
  Emergency full braking: the pedal goes to 100 % in 50 ms and is held. All
  four chambers pass 600 kPa within 0.5 s, settle near supply pressure and
  never exceed it (800 kPa gauge).
duration_s: 4.0
demand:
  segments:
    - hold: 0.5
    - ramp: {to: 100, over: 0.05}
    - hold: 3.0
    - step: 0
expect:
  - {id: all-chambers-600kpa-in-0.5s, kind: reaches, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], value: 600, after: demand_start, within: 0.5}
  - {id: full-pressure-held, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], min: 700, max: 800, during: [2.0, 3.5]}
  - {id: never-above-supply, kind: never_exceeds, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], max: 800}
  - {id: demand-valid, kind: status, signal: DemandState, equals: 1, during: [0.1, 4.0]}
  - {id: nothing-rejected, kind: status, signal: RejectedCrc, equals: 0}
