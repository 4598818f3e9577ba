name: stop-split-mu-abs
description: >
  Full pedal from 80 km/h on split-mu (dry under the left wheels, ice under
  the right), loaded, with the reference ABS: no wheel locks above 15 km/h,
  and the dry side's wheels roll (slip under 0.1). The dry side does not brake
  fully: each axle's two chambers hang on one line (the front on the brake
  valve's delivery, the rear on the relay valve's), and every time the ABS
  lets the ice side's chamber refill, that chamber draws the line and the
  dry side's chamber with it down (docs/model.md, Split-mu and the shared
  lines). The front-left chamber swings between about 440 and 740 kPa (606
  kPa on average, against 749 kPa without the ABS) though its valves pass,
  and the stop is longer than the locked one without the ABS (97 m against
  86 m): the price of keeping the ice-side wheels turning. Yaw is not
  modelled: the truck goes straight.
duration_s: 15.0
vehicle: {set: truck-4x2-loaded, road_left: dry, road_right: ice, v0_kmh: 80}
valves: {abs: reference}
demand:
  breakpoints: "0:0,0.1:0,0.1:100"
expect:
  - {id: no-lock-above-15-kmh, kind: no_wheel_locked, above_kmh: 15, longer_than_s: 0.1}
  - {id: dry-side-rolls, kind: slip_within, wheels: [fl, rl], max: 0.1, above_kmh: 15}
  - {id: dry-front-held-up, kind: within, signal: pk1_kpa, min: 400, during: [1.0, 8.0]}
  - {id: dry-front-drawn-down, kind: within, signal: pk1_kpa, max: 700, during: [4.0, 4.5]}
  - {id: stops, kind: stops_within, max: 100}
