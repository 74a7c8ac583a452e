"""The paper's results on the simulated rig: everything that needs both the rig and the readout.

- `targets`: the paper's numbers and target bands, one loss per row (the one target table).
- `calibrate`: ``s2l-sim calibrate``, the rig measured and fitted against the target table on
  the tuning seeds.
- ``s2l-paper`` / ``make paper``, the report on the evaluation seed sets: `experiments`,
  `datasets` (simulated, as bags or in memory), `judging` (each row met / not met), `figures`.
"""
