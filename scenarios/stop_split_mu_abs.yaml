name: stop-split-mu-abs
description: >
  Full pedal from 50 km/h on split-mu (dry under the left wheels, ice under
  the right), loaded, with the reference ABS (no yaw-moment limitation) and
  the driver of the testers holding the lane (pure pursuit on a straight
  line): no wheel locks above 15 km/h, and the dry side's wheels roll (slip
  under 0.1). The dry side does not brake fully: each axle's two chambers
  hang on one line (the front on the brake valve's delivery, the rear on the
  relay valve's), and every time the ABS lets the ice side's chamber refill,
  that chamber draws the line and the dry side's chamber with it down
  (docs/model.md, Split-mu and the shared lines). The front-left chamber
  swings between about 460 and 730 kPa (654 kPa on average while braking
  above 15 km/h, against 749 kPa without the ABS) though its valves pass.
  The dry side's brake forces yaw the truck to the left: the driver needs
  about 190 deg of steering in the first 2 s, more than UN R13 Annex 13
  allows (r13_split_surface_loaded_no_limit.yaml); from 80 km/h it spins.
duration_s: 15.0
vehicle: {set: truck-4x2-loaded, road_left: dry, road_right: ice, v0_kmh: 50}
driver: straight
valves: {abs: reference}
demand:
  breakpoints: "0:0,0.1:0,0.1:100"
expect:
  - {id: no-lock-above-15-kmh, kind: no_wheel_locked, above_kmh: 15, longer_than_s: 0.1}
  - {id: dry-side-rolls, kind: slip_within, wheels: [fl, rl], max: 0.1, above_kmh: 15}
  - {id: dry-front-held-up, kind: within, signal: pk1_kpa, min: 400, during: [1.0, 8.0]}
  - {id: dry-front-drawn-down, kind: within, signal: pk1_kpa, max: 700, during: [4.0, 4.5]}
  - {id: stops, kind: stops_within, max: 45}
  - {id: keeps-its-lane, kind: lane, max: 1.2}
