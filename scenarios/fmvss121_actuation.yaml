name: fmvss121-actuation
description: >
  FMVSS 121 S5.3.3 brake actuation time: with the service reservoirs at
  100 psi (689.5 kPa), every brake chamber reaches 60 psi (413.7 kPa) within
  0.45 s of the first movement of the service brake control (full
  application, as fast as a driver can: 50 ms).
duration_s: 2.0
parameters:
  supply.p_s: 689.5
demand:
  segments:
    - hold: 0.2
    - ramp: {to: 100, over: 0.05}
    - hold: 1.8
expect:
  - {id: every-chamber-60psi-within-0.45s, kind: reaches, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], value: 413.7, after: demand_start, within: 0.45}
  - {id: reservoirs-at-100psi, kind: within, signals: [pz1_kpa, pz2_kpa, pz3_kpa], min: 689.4, max: 689.6, at: 0.0}
