name: r13-split-surface-loaded-no-limit
description: >
  UN R13 Annex 13 split-surface braking (its 5.3.5) for the loaded truck,
  as r13_split_surface_loaded_yaw_limit.yaml but with the per-wheel
  reference ABS alone (no yaw-moment limitation): the dry side's brake
  forces yaw the truck to the left, and the driver needs more steering in
  the first 2 s than the Annex allows (120 deg). This scenario's verdict is
  that failure: an ABS without the limitation does not pass 5.3.5.
duration_s: 8.0
vehicle: {set: truck-4x2-loaded, road_left: dry, road_right: ice, v0_kmh: 50}
valves: {abs: reference, yaw_limit: false}
driver: straight
demand:
  breakpoints: "0:0,0.1:0,0.1:100"
expect:
  - {id: needs-more-than-120-deg, kind: steering_correction, min: 120, first_s: 2}
  - {id: no-lock-above-15-kmh, kind: no_wheel_locked, above_kmh: 15, longer_than_s: 0.1}
