name: r13-response-time
description: >
  UN ECE R13 Annex 6 response time: the control is actuated over its full
  travel in 0.2 s, and the least favourable chamber reaches 75 % of its
  asymptotic pressure within 0.6 s of the start of actuation. The pedal is
  held to the end, so the final value is the asymptote.
duration_s: 4.0
demand:
  segments:
    - hold: 0.3
    - ramp: {to: 100, over: 0.2}
    - hold: 3.5
expect:
  - {id: 75pct-of-asymptote-within-0.6s, kind: reaches, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], fraction_of_final: 0.75, after: demand_start, within: 0.6}
  - {id: asymptote-reached, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], min: 700, during: [3.0, 4.0]}
