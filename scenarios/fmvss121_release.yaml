name: fmvss121-release
description: >
  FMVSS 121 S5.3.4 brake release time: from a full application above 95 psi
  (655 kPa) in every chamber, each chamber falls to 5 psi (34.5 kPa) within
  0.55 s of the first movement of the control towards release. Starting above
  95 psi (the default 800 kPa supply) makes the test stricter, not easier.
duration_s: 3.5
demand:
  segments:
    - hold: 0.2
    - ramp: {to: 100, over: 0.05}
    - hold: 2.0
    - ramp: {to: 0, over: 0.05}
    - hold: 1.0
expect:
  - {id: above-95psi-before-release, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], min: 655, at: 2.25}
  - {id: every-chamber-5psi-within-0.55s, kind: reaches, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], value: 34.5, direction: falling, after: release_start, within: 0.55}
