name: stop-ice-abs
description: >
  Full pedal from 40 km/h on ice, loaded, with the reference ABS: no wheel
  locks above 15 km/h, and the stop takes about v0 / (k_mu mu_peak g) = 28 s
  (k_mu 0.8, mu_peak 0.05): within 190 m (the resistances shorten it).
duration_s: 35.0
vehicle: {set: truck-4x2-loaded, road: ice, v0_kmh: 40}
valves: {abs: reference}
demand:
  breakpoints: "0:0,0.1:0,0.1:100"
expect:
  - {id: no-lock-above-15-kmh, kind: no_wheel_locked, above_kmh: 15, longer_than_s: 0.1}
  - {id: stops, kind: stops_within, max: 190}
