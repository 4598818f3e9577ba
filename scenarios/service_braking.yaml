name: service-braking
description: >
  Service braking at three pedal levels (30, 50, 70 %), each held until the
  chambers settle, then released. Each level settles at its lap pressure
  (higher for a higher pedal; the rear axle's relay valve a little above the
  front), the sensors on the bus agree, and every release brings the chambers
  back to atmosphere.
duration_s: 9.0
demand:
  breakpoints: "0:0,0.5:0,0.6:30,2:30,2.1:0,3:0,3.1:50,5:50,5.1:0,6:0,6.1:70,8:70,8.1:0"
expect:
  - {id: lap-30pct-front, kind: within, signals: [pk1_kpa, pk2_kpa], min: 30, max: 50, during: [1.8, 2.0]}
  - {id: lap-30pct-rear, kind: within, signals: [pk3_kpa, pk4_kpa], min: 70, max: 100, during: [1.8, 2.0]}
  - {id: lap-50pct, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], min: 250, max: 350, during: [4.8, 5.0]}
  - {id: lap-70pct, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], min: 500, max: 600, during: [7.8, 8.0]}
  - {id: released-after-30pct, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], max: 5, at: 2.9}
  - {id: released-after-50pct, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], max: 5, at: 5.9}
  - {id: released-at-end, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], max: 5, at: 9.0}
  - {id: sensors-follow-the-model, kind: within, signal: bus.CHAMBER_PRESSURES.PressureRR, min: 500, max: 600, during: [7.8, 8.0]}
  - {id: frames-at-100-hz, kind: frame_rate, message: CHAMBER_PRESSURES, min_hz: 99, max_hz: 101}
