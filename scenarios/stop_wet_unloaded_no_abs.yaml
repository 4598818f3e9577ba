name: stop-wet-unloaded-no-abs
description: >
  Full pedal from 80 km/h on a wet road, unloaded, without ABS: the brakes are
  sized for the loaded truck, so the rear wheels lock within a second (the
  front ones too) and the truck slides to a stop in 58.5 m.
duration_s: 8.0
vehicle: {set: truck-4x2-unloaded, road: wet, v0_kmh: 80}
demand:
  breakpoints: "0:0,0.1:0,0.1:100"
expect:
  - {id: rear-wheels-lock, kind: wheel_locks, wheels: [rl, rr], within: 1.0}
  - {id: stops, kind: stops_within, max: 61.2}
