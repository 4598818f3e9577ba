name: r13-split-surface-loaded-yaw-limit
description: >
  UN R13 Annex 13 split-surface braking (its 5.3.5) for the loaded truck:
  full pedal from 50 km/h with dry asphalt under the left wheels and ice
  under the right (k_H / k_L about 23, the Annex asks at least 2), the
  reference ABS with its yaw-moment limitation (the high-mu front wheel's
  pressure at most the low side's plus 150 kPa/s, the rear axle select-low)
  and the driver holding a straight line. The steering correction stays
  within the Annex's 120 deg in the first 2 s and 240 deg overall, and no
  wheel crosses the boundary between the surfaces (|Y| under half the rear
  track, 0.925 m). The price is the stop: the rear axle brakes at the ice's
  level, and the stop is long (the reference ABS does not reach the
  Annex's braking rate on split surfaces, z >= 0.75 (4 k_L + k_H) / 5; an
  EBS under test should). Without the limitation:
  r13_split_surface_loaded_no_limit.yaml.
duration_s: 16.0
vehicle: {set: truck-4x2-loaded, road_left: dry, road_right: ice, v0_kmh: 50}
valves: {abs: reference, yaw_limit: true}
driver: straight
demand:
  breakpoints: "0:0,0.1:0,0.1:100"
expect:
  - {id: correction-first-2-s, kind: steering_correction, max: 120, first_s: 2}
  - {id: correction-overall, kind: steering_correction, max: 240}
  - {id: stays-on-its-surfaces, kind: lane, max: 0.925}
  - {id: no-lock-above-15-kmh, kind: no_wheel_locked, above_kmh: 15, longer_than_s: 0.1}
  - {id: stops, kind: stops_within, max: 130}
