"""The project's Fast DDS participant profile: a shared-memory segment that holds camera images.

Fast DDS (rmw_fastrtps_cpp, the middleware of the wheels and of a default Jazzy install) gives
each participant a 512 KiB shared-memory segment. A 640x480 bgr8 Image (921.6 kB) does not fit,
so it went over UDP in fragments instead: at 30 Hz a Python subscriber received 12-18 images/s,
and the reliable samples of the publishing participant (rig_sim's camera/markers and
bending/raw) waited up to the writers' 3 s heartbeat for their repair. The profile
(config/fastdds_profile.xml) makes the segment 16 MiB, everything else as Fast DDS's default.

The publishing participant's segment is what counts, so every s2l node (node_main.run_node) and
the test harness (tests/ros_harness.py) apply it before rclpy.init; processes they start inherit
it. A profile file the caller names in FASTRTPS_DEFAULT_PROFILES_FILE (or Fast DDS 3's
FASTDDS_DEFAULT_PROFILES_FILE) is kept. With another middleware the variable does nothing.
"""
from __future__ import annotations

import os
import pathlib
from collections.abc import MutableMapping

from .paths import package_file

#: The environment variable Fast DDS 2.x reads its XML profiles from (and Fast DDS 3's name).
PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
PROFILE_ENV_FASTDDS3 = "FASTDDS_DEFAULT_PROFILES_FILE"


def profile_path() -> pathlib.Path:
    """The shipped profile: share/s2l_common/config/fastdds_profile.xml (or the source tree's)."""
    return package_file("s2l_common", "config/fastdds_profile.xml", pathlib.Path(__file__).resolve().parents[1])


def use_project_profile(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Point Fast DDS at the project's profile, unless a profile file is named already.

    Call it before rclpy.init (the participant reads the profile when it is created).

    Args:
        environ: the environment to set (default: os.environ, which child processes inherit).

    Returns:
        The profile file in effect: the one named already, else the project's; None when
        neither is named and the project's file is missing (Fast DDS's defaults then).
    """
    env = os.environ if environ is None else environ
    for name in (PROFILE_ENV, PROFILE_ENV_FASTDDS3):
        if env.get(name):
            return env[name]
    path = profile_path()
    if not path.is_file():
        return None
    env[PROFILE_ENV] = str(path)
    return str(path)
