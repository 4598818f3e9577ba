name: sine-with-dwell-wet-unloaded-esc
description: >
  A sine-with-dwell on wet asphalt, unloaded, coasting from 80 km/h: a 0.7 Hz
  sine of 270 deg at the steering wheel, a 0.5 s dwell at its second peak,
  then back to the centre (the steering robot limited to 1000 deg/s, the
  sine's steepest parts turned at that rate). FMVSS 126 S5.2's criterion
  (a light-vehicle rule, taken here as the criterion, not as a heavy
  vehicle's requirement): the yaw rate 1.75 s after the steer ends is at
  most 20 % of its first peak after the steering changed sign. With the
  reference ESC (oversteer: the outer front wheel braked by pressure
  demand) it is; without (sine_with_dwell_wet_unloaded_no_esc.yaml) it is
  not.
duration_s: 7.0
vehicle: {set: truck-4x2-unloaded, road: wet, v0_kmh: 80}
valves: {abs: reference, esc: reference}
steer: "0:0,1:0,1.02:19.8,1.04:39.6,1.06:59.4,1.08:79.2,1.1:99,1.12:118.8,1.14:138.6,1.16:158.4,1.18:178.2,1.2:198,1.22:217.8,1.24:234.95,1.26:245.73,1.28:254.61,1.3:261.52,1.32:266.41,1.34:269.23,1.36:269.98,1.38:268.64,1.4:265.22,1.42:259.75,1.44:252.27,1.46:242.84,1.48:231.53,1.5:218.43,1.52:203.65,1.54:187.29,1.56:169.48,1.58:150.36,1.6:130.56,1.62:110.76,1.64:90.96,1.66:71.16,1.68:51.36,1.7:31.56,1.72:11.76,1.74:-8.04,1.76:-27.84,1.78:-47.64,1.8:-67.44,1.82:-87.24,1.84:-107.04,1.86:-126.84,1.88:-146.64,1.9:-166.44,1.92:-186.24,1.94:-206.04,1.96:-225.84,1.98:-245.64,2:-256.79,2.02:-263.12,2.04:-267.42,2.06:-269.66,2.08:-270,2.1:-270,2.12:-270,2.14:-270,2.16:-270,2.18:-270,2.2:-270,2.22:-270,2.24:-270,2.26:-270,2.28:-270,2.3:-270,2.32:-270,2.34:-270,2.36:-270,2.38:-270,2.4:-270,2.42:-270,2.44:-270,2.46:-270,2.48:-270,2.5:-270,2.52:-270,2.54:-270,2.56:-270,2.58:-269.81,2.6:-267.87,2.62:-263.86,2.64:-257.81,2.66:-249.77,2.68:-239.8,2.7:-227.97,2.72:-214.38,2.74:-199.13,2.76:-182.34,2.78:-164.14,2.8:-144.67,2.82:-124.87,2.84:-105.07,2.86:-85.27,2.88:-65.47,2.9:-45.67,2.92:-25.87,2.94:-6.07,2.94857:0"
demand:
  breakpoints: "0:0"
expect:
  - {id: yaw-ratio-at-1-75-s, kind: yaw_rate_ratio, after_s: 1.75, max: 0.2}
  - {id: no-lock, kind: no_wheel_locked, above_kmh: 15, longer_than_s: 0.1}
