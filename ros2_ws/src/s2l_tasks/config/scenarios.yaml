# Scenarios for `make demo SCENARIO=<name>` (s2l-demo --scenario <name>).
#
# rig:       what the simulated rig hides (rig_sim parameters; the payload position is relative
#            to the bar's centre, where the first grasp closes)
# training:  how the readout is trained when it does not exist yet: trials generated on the
#            simulated rig with `s2l-sim generate`, trained with `s2l-train`
scenarios:
  task3:
    description: "Task III (paper Sec. 3.3): 60 g hidden at o = +4 in the bar; readout trained on o = -3/+3 (14 + 14 trials)"
    rig: {arm: bending, container: bar, payload_mass_g: 60.0, payload_position: "+4", seed: 7}
    training: {arm: bending, container: bar, mass: 60, positions: ["-3", "+3"], trials: 14, seed: 2,
               representation: summary}
  task3_left:
    description: "Task III mirrored: 60 g hidden at o = -4"
    rig: {arm: bending, container: bar, payload_mass_g: 60.0, payload_position: "-4", seed: 8}
    training: {arm: bending, container: bar, mass: 60, positions: ["-3", "+3"], trials: 14, seed: 2,
               representation: summary}
  bar_plus2:
    description: "Interpolation: 60 g at o = +2 with the o = -3/+3 readout"
    rig: {arm: bending, container: bar, payload_mass_g: 60.0, payload_position: "+2", seed: 9}
    training: {arm: bending, container: bar, mass: 60, positions: ["-3", "+3"], trials: 14, seed: 2,
               representation: summary}
  cross_100g:
    description: "Task I: 100 g hidden at coor2 in the cross; readout trained on coor1..coor4 (20 trials each, raw)"
    rig: {arm: bending, container: cross, payload_mass_g: 100.0, payload_position: "coor2", seed: 10}
    training: {arm: bending, container: cross, mass: 100, positions: [coor1, coor2, coor3, coor4], trials: 20,
               seed: 1, representation: raw}
