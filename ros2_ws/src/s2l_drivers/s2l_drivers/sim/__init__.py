"""The simulated shake-to-learn rig (MuJoCo), ROS-free core. See docs/simulation.md.

    from s2l_drivers.sim.params import SimParams, TrialSpec
    from s2l_drivers.sim.batch import BatchSimulator      # many trials, mujoco.rollout
    from s2l_drivers.sim.stepper import RigSim            # step-wise real-time API
    from s2l_drivers.sim.dataset import generate_bag      # trials -> rosbag2 MCAP bag
    # CLI: s2l-sim generate ... (s2l_drivers.sim.cli)

Importing this package picks the offscreen GL backend (MUJOCO_GL) before mujoco is imported.
"""

from . import _gl  # noqa: F401  (must run before any `import mujoco`)
from .params import SimParamError, SimParams, TrialSpec  # noqa: F401
