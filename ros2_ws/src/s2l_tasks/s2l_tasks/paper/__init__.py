"""The paper's results on the simulated rig: everything that needs both the rig and the readout.

- `targets`: the paper's numbers and target bands, one loss per row (the one target table).
- `calibrate`: ``s2l-sim calibrate``, the rig measured and fitted against the target table on
  the tuning seeds.
- ``s2l-paper`` / ``make paper``, the report on the evaluation seed sets: `seed_sets` (dataset
  seeds), `datasets` (simulated, as bags or in memory), `experiments` (one function per
  experiment), `judging` (each row of the target table met / not met), `findings` (the judged
  rows and the findings), `figures` (PNGs), `report` (README.md) and `cli` (the command line).
"""
