name: stop-wheel-sensor-dropout-abs
description: >
  The wet, unloaded ABS stop of stop-wet-unloaded-abs, with the rear left
  wheel-speed sensor losing its signal at 1 s (it reads 0 km/h). The reference
  ABS takes the reading for a failed sensor (it fell faster than a wheel can)
  and falls back to no ABS on that wheel: the rear left wheel locks, the
  others stay under control.
duration_s: 8.0
vehicle: {set: truck-4x2-unloaded, road: wet, v0_kmh: 80}
valves: {abs: reference}
demand:
  breakpoints: "0:0,0.1:0,0.1:100"
faults:
  - {id: rl-sensor-lost, kind: wheel_sensor_dropout, sensor: wrl, start: 1.0}
expect:
  - {id: the-others-do-not-lock, kind: no_wheel_locked, wheels: [fl, fr, rr], above_kmh: 15, longer_than_s: 0.1}
  - {id: rear-left-locks-without-abs, kind: wheel_locks, wheels: [rl], within: 2.0}
