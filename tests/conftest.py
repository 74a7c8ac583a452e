"""Suite-wide test set-up: one private DDS domain per test run, loopback-only discovery.

Run the suite with `make test` (it builds the workspace and sources its environment first).
"""
from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

# Each test run gets its own ROS_DOMAIN_ID so that parallel runs (or other DDS programs on this
# machine) never see each other's topics. Child processes inherit it through the environment.
# Fast DDS with default ports supports domain ids 0..232; stay clear of the common low ones.
if "S2L_TEST_DOMAIN_ID" in os.environ:
    os.environ["ROS_DOMAIN_ID"] = os.environ["S2L_TEST_DOMAIN_ID"]
else:
    os.environ["ROS_DOMAIN_ID"] = str(100 + os.getpid() % 130)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


# Property tests (hypothesis): the profile "s2l" keeps `make test` fast and reproducible (the
# same examples every run, no example database written into the tree, no per-example deadline:
# a shared CI core is slow at times); "thorough" draws fresh random examples, ten times as many
# (`S2L_HYPOTHESIS_PROFILE=thorough`, as `make bench` runs them). Each property sets its own
# count relative to the profile's with mutations.examples(n).
settings.register_profile("s2l", max_examples=100, deadline=None, derandomize=True, database=None,
                          print_blob=True, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", settings.get_profile("s2l"), max_examples=1000, derandomize=False)
settings.load_profile(os.environ.get("S2L_HYPOTHESIS_PROFILE", "s2l"))


def pytest_report_header(config):
    return [f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} (private to this test run)",
            f"hypothesis profile {settings.get_current_profile_name()} (S2L_HYPOTHESIS_PROFILE)"]


import pytest  # noqa: E402


@pytest.fixture
def ros():
    """A test node on its own context and executor; stops every launched executable after."""
    from ros_harness import RosHarness

    harness = RosHarness()
    yield harness
    harness.close()
