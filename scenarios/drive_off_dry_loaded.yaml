name: drive-off-dry-loaded
description: >
  The loaded truck drives off from standing on a dry, flat road with the
  accelerator floored: the launch clutch slips with the engine held at
  1200 rpm, the automated gearbox shifts up from 2nd each time the engine
  passes 1500 rpm, and the truck passes 50 km/h within 16 s; the governor
  holds the engine below 1900 rpm (docs/model.md, The drive).
duration_s: 16.0
vehicle: {set: truck-4x2-loaded, road: dry}
accel: "0:100"
demand:
  breakpoints: "0:0"
expect:
  - {id: fifty-within-16-s, kind: within, signal: v_kmh, min: 50, during: [15.9, 16.0]}
  - {id: starts-in-2nd, kind: within, signal: gear, equals: 2, during: [0.02, 0.5]}
  - {id: through-the-gears, kind: within, signal: gear, min: 8, during: [15.9, 16.0]}
  - {id: governed, kind: never_exceeds, signal: ne_rpm, max: 1900}
