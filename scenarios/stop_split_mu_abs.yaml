name: stop-split-mu-abs
description: >
  Full pedal from 80 km/h on split-mu (dry under the left wheels, ice under
  the right), loaded, with the reference ABS: no wheel locks above 15 km/h.
  Yaw is not modelled: the truck goes straight, and the ABS controls each
  wheel alone (no select-low), so the dry side brakes fully.
duration_s: 15.0
vehicle: {set: truck-4x2-loaded, road_left: dry, road_right: ice, v0_kmh: 80}
valves: {abs: reference}
demand:
  breakpoints: "0:0,0.1:0,0.1:100"
expect:
  - {id: no-lock-above-15-kmh, kind: no_wheel_locked, above_kmh: 15, longer_than_s: 0.1}
  - {id: stops, kind: stops_within, max: 120}
