# Scenarios for `make demo SCENARIO=<name>` (s2l-demo --scenario <name>).
#
# rig:       what the simulated rig hides (rig_sim parameters; the payload position is relative
#            to the bar's centre, where the first grasp closes)
# training:  how the readout is trained when it does not exist yet: trials generated on the
#            simulated rig with `s2l-sim generate`, trained with `s2l-train`
# paper:     what the paper reports for this task, printed beside the run's summary: `task` (where
#            in the paper), `decoded` (its decoding result, in words), optionally `tilt_deg`
#            [after the first grasp, after the regrasp] (signed like SimTruth.tilt_deg: positive
#            when the bar's +x end is lower)
# check:     how `s2l-demo --repeat K` (`make demo-check`) judges the runs (s2l_tasks/demo_tally.py):
#            right_min = fraction of runs whose regrasp (cross: decoded label) must be right, the
#            claim that decides the exit status; exact_min = fraction decoded exactly the truth, a
#            target that is reported; tilt_band_deg = how far the tilt after the regrasp may land
#            from paper.tilt_deg[1]
# ood_action: inference_node's answer to a window its calibrated readout flags out of the
#            training distribution (docs/readout.md, Confidence): reject (default) or warn. The
#            bar scenarios decode offsets the readout never saw (+-4, +2 from +-3): their
#            windows are out of the training distribution by design, so they warn.
scenarios:
  task3:
    description: "Task III (paper Sec. 3.3): 60 g hidden at o = +4 in the bar; readout trained on o = -3/+3 (14 + 14 trials)"
    rig: {arm: bending, container: bar, payload_mass_g: 60.0, payload_position: "+4", seed: 7}
    training: {arm: bending, container: bar, mass: 60, positions: ["-3", "+3"], trials: 14, seed: 2,
               representation: summary}
    paper: {task: "Task III (Sec. 3.3, Fig. 5)", tilt_deg: [43.15, 21.51],
            decoded: "+4 consistently decoded (the +4 condition repeated ten times)"}
    check: {right_min: 0.9, exact_min: 0.8, tilt_band_deg: 3.0}     # issue 10, item 4
    ood_action: warn
  task3_left:
    description: "Task III mirrored: 60 g hidden at o = -4"
    rig: {arm: bending, container: bar, payload_mass_g: 60.0, payload_position: "-4", seed: 8}
    training: {arm: bending, container: bar, mass: 60, positions: ["-3", "+3"], trials: 14, seed: 2,
               representation: summary}
    paper: {task: "Task III (Sec. 3.3, Fig. 5), mirrored: the paper ran o = +4 only", tilt_deg: [-43.15, -21.51],
            decoded: "+4 consistently decoded (here mirrored: -4)"}
    check: {right_min: 0.9, exact_min: 0.8, tilt_band_deg: 3.0}
    ood_action: warn
  bar_plus2:
    description: "Interpolation: 60 g at o = +2 with the o = -3/+3 readout"
    rig: {arm: bending, container: bar, payload_mass_g: 60.0, payload_position: "+2", seed: 9}
    training: {arm: bending, container: bar, mass: 60, positions: ["-3", "+3"], trials: 14, seed: 2,
               representation: summary}
    # no tilt reference: the paper's tilts are Task III's (+4); +2 calls for a 1-cell regrasp
    paper: {task: "Task II, Fig. 4E (interpolation: readout trained on o = +-3, tested on +-2 and +-3)",
            decoded: "no count given, only the plotted outputs (nearest-target decoding among -3, -2, +2, +3; the demo decodes among all nine cells)"}
    check: {right_min: 0.9}
    ood_action: warn
  cross_100g:
    description: "Task I: 100 g hidden at coor2 in the cross; readout trained on coor1..coor4 (20 trials each, raw)"
    rig: {arm: bending, container: cross, payload_mass_g: 100.0, payload_position: "coor2", seed: 10}
    training: {arm: bending, container: cross, mass: 100, positions: [coor1, coor2, coor3, coor4], trials: 20,
               seed: 1, representation: raw}
    # no regrasp along the cross (the paper regrasps only the bar): the run is judged by the decoded coordinate
    paper: {task: "Task I (Sec. 3.1, Fig. 3F)", decoded: "78/80 correct leave-one-out (100 g, bending sensors)"}
    check: {right_min: 0.9}
