name: stop-r13-type0-n3
description: >
  ECE R13 Annex 4, type-0 test of an N3 vehicle, engine disconnected: the loaded
  truck on a dry road, full pedal at 80 km/h. The limits are R13's: stopping
  distance s <= 0.15 v + v^2/130 = 61.2 m (v = 80 km/h) and a mean fully
  developed deceleration (between 0.8 v and 0.1 v) of at least 5.0 m/s^2; and
  no wheel locks.
duration_s: 8.0
vehicle: {set: truck-4x2-loaded, road: dry, v0_kmh: 80}
demand:
  breakpoints: "0:0,0.1:0,0.1:100"
expect:
  - {id: stopping-distance, kind: stops_within, max: 61.2}
  - {id: mfdd, kind: mfdd_at_least, min: 5.0}
  - {id: no-lock, kind: no_wheel_locked, above_kmh: 1, longer_than_s: 0}
