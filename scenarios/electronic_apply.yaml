name: electronic-apply
description: >
  An electronic apply with no pedal, as an AEBS asks for one: every modulator
  closes its backup valve and opens its inlet (B+I) at 0.2 s, and the chambers
  fill from the reservoirs: 80 % of the reservoir pressure (640 kPa) within
  0.4 s.
duration_s: 1.5
vehicle: {set: truck-4x2-loaded, v0_kmh: 0}
valves: {file: data/electronic_apply_valves.csv}
demand:
  breakpoints: "0:0"
expect:
  - {id: chambers-640kpa-in-0.4s, kind: reaches, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], value: 640, after: 0.2, within: 0.4}
  - {id: never-above-supply, kind: never_exceeds, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], max: 800}
