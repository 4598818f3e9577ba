name: pressure-demand-step
description: >
  A pressure-demand step of 300 kPa on every wheel at 0.2 s, no pedal: the
  modulators' inlet and exhaust follow the error in a 20 kPa band, and every
  chamber settles within +-15 kPa in 0.3 s.
duration_s: 1.5
vehicle: {set: truck-4x2-loaded, v0_kmh: 0}
valves:
  pressure_demand: {all: "0.2:300"}
demand:
  breakpoints: "0:0"
expect:
  - {id: settled-in-0.3s, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], min: 285, max: 315, during: [0.5, 1.5]}
