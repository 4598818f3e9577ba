name: j-turn-dry-loaded-no-rsc
description: >
  The J-turn of j_turn_dry_loaded_rsc.yaml with the reference ABS alone: the
  rear inner wheel lifts, then the front inner one (judged), and with both
  off the ground for 0.2 s the truck has rolled over: the run ends there.
duration_s: 6.0
vehicle: {set: truck-4x2-loaded, road: dry, v0_kmh: 60}
valves: {abs: reference}
steer: "0:0,1:0,1.3:137"
demand:
  breakpoints: "0:0"
expect:
  - {id: rear-inner-lifts, kind: wheel_lift, wheels: [rl], lifts: true}
  - {id: front-inner-lifts, kind: wheel_lift, wheels: [fl], lifts: true}
  - {id: the-right-side-stays, kind: wheel_lift, wheels: [fr, rr], lifts: false}
