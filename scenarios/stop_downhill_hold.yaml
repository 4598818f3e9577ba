name: stop-downhill-hold
description: >
  The loaded truck braked to rest on a 10 % downhill (dry) from 40 km/h, held
  there by the brakes, and released: the grade takes g sin(theta) = 0.98 m/s^2
  off the deceleration, so the bound on the distance is ECE R13's type-0 form
  with that deceleration taken off its 5.0 m/s^2 (s <= 0.15 v + v^2 / (2 3.6^2
  (130 / (2 3.6^2) - 0.976)) = 21.3 m at 40 km/h); braked, it stands exactly
  still (docs/model.md, [V-10]); released, it rolls off downhill.
duration_s: 7.0
vehicle: {set: truck-4x2-loaded, road: dry, v0_kmh: 40, grade_pct: -10}
demand:
  breakpoints: "0:0,0.1:0,0.1:100,5:100,5.1:0"
expect:
  - {id: stopping-distance, kind: stops_within, max: 21.3}
  - {id: no-lock, kind: no_wheel_locked, above_kmh: 1, longer_than_s: 0}
  - {id: held, kind: within, signal: bus.EMULATOR_TRUTH.Stopped, equals: 1, during: [3.5, 5.0]}
  - {id: rolls-off, kind: reaches, signal: bus.EMULATOR_TRUTH.VehicleSpeed, value: 2.0, after: release_start,
     within: 1.5}
