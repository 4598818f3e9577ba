name: csv-demand
description: >
  The demand read from a CSV of t, percent (data/pedal_steps.csv): 40 % then
  80 %, then release. Each step settles at its own lap pressure.
duration_s: 4.5
demand:
  csv: data/pedal_steps.csv
expect:
  - {id: lap-at-40pct, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], min: 150, max: 250, during: [1.8, 2.0]}
  - {id: lap-at-80pct, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], min: 600, max: 720, during: [3.3, 3.5]}
  - {id: released, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], max: 5, at: 4.5}
