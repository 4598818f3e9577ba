name: rear-reservoir-loss
description: >
  The rear axle's supply reservoir Z3 (the relay valve's) is empty from the
  start. A full application brakes the front axle normally; the rear
  chambers stay at atmospheric pressure.
duration_s: 4.0
initial:
  drained: [Z3]
demand:
  breakpoints: "0:0,0.5:0,0.55:100,3:100,3.05:0"
expect:
  - {id: front-axle-normal, kind: within, signals: [pk1_kpa, pk2_kpa], min: 700, max: 800, during: [2.0, 3.0]}
  - {id: rear-axle-unbraked, kind: never_exceeds, signals: [pk3_kpa, pk4_kpa], max: 5}
  - {id: z3-reads-empty-on-the-bus, kind: within, signal: bus.CIRCUIT_PRESSURES_1.PressureZ3, max: 1}
