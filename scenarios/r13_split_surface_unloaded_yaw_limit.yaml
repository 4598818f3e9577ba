name: r13-split-surface-unloaded-yaw-limit
description: >
  UN R13 Annex 13 split-surface braking (its 5.3.5) for the unloaded truck:
  as the loaded one (r13_split_surface_loaded_yaw_limit.yaml), 8 t. With the
  reference ABS's yaw-moment limitation the steering correction stays within
  120 deg in the first 2 s and 240 deg overall, and no wheel crosses the
  boundary between the surfaces (|Y| under half the rear track, 0.925 m).
duration_s: 10.0
vehicle: {set: truck-4x2-unloaded, road_left: dry, road_right: ice, v0_kmh: 50}
valves: {abs: reference, yaw_limit: true}
driver: straight
demand:
  breakpoints: "0:0,0.1:0,0.1:100"
expect:
  - {id: correction-first-2-s, kind: steering_correction, max: 120, first_s: 2}
  - {id: correction-overall, kind: steering_correction, max: 240}
  - {id: stays-on-its-surfaces, kind: lane, max: 0.925}
  - {id: no-lock-above-15-kmh, kind: no_wheel_locked, above_kmh: 15, longer_than_s: 0.1}
  - {id: stops, kind: stops_within, max: 80}
