name: stop-wet-unloaded-abs
description: >
  The stop of stop-wet-unloaded-no-abs with the reference ABS closing the loop
  on the wheel-speed sensors: ECE R13 Annex 13 asks that no wheel lock above
  15 km/h (here: not for longer than 0.1 s), and the stop is no longer than the
  locked one (58.5 m in stop-wet-unloaded-no-abs). Above 20 km/h it holds the
  slip under 0.5 (0.275 offline and in lock-step, which give the same frames;
  up to 0.62 near 15 km/h live on the wall clock, with answers a frame late,
  so the bound starts at 20 km/h).
duration_s: 8.0
vehicle: {set: truck-4x2-unloaded, road: wet, v0_kmh: 80}
valves: {abs: reference}
demand:
  breakpoints: "0:0,0.1:0,0.1:100"
expect:
  - {id: no-lock-above-15-kmh, kind: no_wheel_locked, above_kmh: 15, longer_than_s: 0.1}
  - {id: no-longer-than-locked, kind: stops_within, max: 58.5}
  - {id: slip-bounded, kind: slip_within, max: 0.5, above_kmh: 20}
