name: chamber-leak
description: >
  A 5 mm leak opens in the rear-left chamber S3 at 2 s of a held 60 %
  application and closes at 4 s. The relay valve feeds the leak, so S3 sags
  about 25 kPa below S4 but holds most of its pressure; S4 and the front
  axle are untouched, and S3 recovers once the leak closes.
duration_s: 6.0
faults:
  - {id: s3-leak, kind: leak, at: pk3, diameter_mm: 5, start: 2.0, end: 4.0}
demand:
  breakpoints: "0:0,0.5:0,0.6:60,5:60,5.1:0"
expect:
  - {id: s3-sags, kind: within, signal: pk3_kpa, max: 415, during: [3.0, 4.0]}
  - {id: s4-holds, kind: within, signal: pk4_kpa, min: 420, max: 460, during: [1.5, 5.0]}
  - {id: front-holds, kind: within, signals: [pk1_kpa, pk2_kpa], min: 400, during: [1.5, 5.0]}
  - {id: s3-recovers, kind: reaches, signal: pk3_kpa, value: 420, after: fault_end:s3-leak, within: 0.5}
