name: long-pipes-10m
description: >
  The four long pipes (5, 6, 8, 9) at 10 m instead of 5 m: a full application
  is slower (the front chambers need more than 0.3 s to pass 600 kPa, against
  0.24 s with 5 m pipes) but still reaches full pressure.
duration_s: 3.0
parameters:
  pipes.pipe5_length: 10
  pipes.pipe6_length: 10
  pipes.pipe8_length: 10
  pipes.pipe9_length: 10
demand:
  breakpoints: "0:0,0.5:0,0.55:100"
expect:
  - {id: front-slower-than-with-5m, kind: within, signals: [pk1_kpa, pk2_kpa], max: 600, at: 0.8}
  - {id: front-600kpa-within-0.6s, kind: reaches, signals: [pk1_kpa, pk2_kpa], value: 600, after: demand_start, within: 0.6}
  - {id: full-pressure, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], min: 700, during: [2.5, 3.0]}
