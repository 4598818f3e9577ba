name: sine-demand-noisy-sensor
description: >
  A sine demand (45 +- 15 % at 0.5 Hz) after a ramp, with seeded Gaussian
  noise (sigma 4 kPa) on the front-left pressure sensor from 2 s. The chambers
  follow the sine between the lap pressures of 30 % and 60 %; the noise shows
  on the sensor and on the bus, never in the model.
duration_s: 8.0
faults:
  - {id: noisy-fl, kind: sensor_noise, sensor: pk1, sigma: 4.0, seed: 42, start: 2.0}
demand:
  segments:
    - hold: 0.5
    - ramp: {to: 45, over: 0.5}
    - sine: {mean: 45, amplitude: 15, period: 2.0, for: 6.0}
    - step: 0
expect:
  - {id: follows-the-sine, kind: within, signals: [pk2_kpa, pk3_kpa, pk4_kpa], min: 200, max: 450, during: [2.0, 7.0]}
  - {id: model-front-left-as-front-right, kind: within, signal: pk1_kpa, min: 215, max: 412, during: [2.0, 7.0]}
  - {id: noisy-but-bounded-on-the-bus, kind: within, signal: bus.CHAMBER_PRESSURES.PressureFL, min: 190, max: 440, during: [2.0, 7.0]}
