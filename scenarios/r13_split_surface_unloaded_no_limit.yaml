name: r13-split-surface-unloaded-no-limit
description: >
  UN R13 Annex 13 split-surface braking (its 5.3.5) for the unloaded truck
  with the per-wheel reference ABS alone: the light truck spins (the
  driver's steering reaches full lock) and leaves its surfaces. This
  scenario's verdict is that failure.
duration_s: 8.0
vehicle: {set: truck-4x2-unloaded, road_left: dry, road_right: ice, v0_kmh: 50}
valves: {abs: reference, yaw_limit: false}
driver: straight
demand:
  breakpoints: "0:0,0.1:0,0.1:100"
expect:
  - {id: needs-more-than-120-deg, kind: steering_correction, min: 120, first_s: 2}
  - {id: needs-more-than-240-deg, kind: steering_correction, min: 240}
  - {id: leaves-its-surfaces, kind: reaches, signal: Y_m, value: 0.925, after: demand_start, within: 6}
