name: front-circuit-loss-push-through
description: >
  Circuit I lost: reservoir Z1, which feeds brake-valve section 1 (the rear
  control and the pneumatic pilot of the front section 2), drains from 0.2 s (a 25 mm break).
  Braking fully at 4 s, the section-1 piston pushes the section-2 piston
  mechanically (push-through, eqs. 37-38): the front axle still brakes, the
  rear axle, whose relay valve has lost its control pressure, does not.
duration_s: 7.0
faults:
  - {id: z1-lost, kind: reservoir_drained, reservoir: z1, diameter_mm: 25, start: 0.2}
demand:
  segments:
    - hold: 4.0
    - ramp: {to: 100, over: 0.05}
    - hold: 3.0
expect:
  - {id: z1-empty-before-braking, kind: within, signal: pz1_kpa, max: 5, at: 4.0}
  - {id: front-axle-brakes, kind: within, signals: [pk1_kpa, pk2_kpa], min: 150, during: [5.5, 7.0]}
  - {id: rear-axle-does-not, kind: within, signals: [pk3_kpa, pk4_kpa], max: 5, during: [4.0, 7.0]}
