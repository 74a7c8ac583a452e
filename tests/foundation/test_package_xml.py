"""Each package.xml declares exactly what its package imports (run-time dependencies), by the
rosdep key that installs it; keys that rosdep's own database lacks are in tools/rosdep.yaml.

The map from import names to keys is below: a new third-party import fails here until it is
mapped and declared. Function-level imports count (import_graph.py).
"""
from __future__ import annotations

import sys

import yaml

from import_graph import PYTHON_PACKAGES, ROOT, declared_dependencies, package_imports

#: ROS packages: imported under their own name, which is also their rosdep key
ROS_PACKAGES = {
    "rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "std_srvs", "sensor_msgs", "geometry_msgs",
    "trajectory_msgs", "diagnostic_msgs", "rosgraph_msgs", "action_msgs", "ament_index_python", "launch",
    "launch_ros", "s2l_msgs", "s2l_common", "s2l_drivers", "s2l_inference", "s2l_tasks",
}
#: other libraries: import name -> rosdep key (`-pip` keys install from PyPI)
LIBRARY_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "cv2": "python3-opencv",
    "serial": "python3-serial",
    "tqdm": "python3-tqdm",
    "ruamel": "python3-ruamel.yaml",
    "mujoco": "python3-mujoco-pip",
    "rosbags": "python3-rosbags-pip",
    "mcap": "python3-mcap-pip",
    "nidaqmx": "python3-nidaqmx-pip",
    "pyarrow": "python3-pyarrow-pip",
    "foxglove": "python3-foxglove-sdk-pip",
    "sklearn": "python3-sklearn",
}
#: keys that rosdep's database (ros/rosdistro rosdep/*.yaml) does not have: tools/rosdep.yaml
KEYS_NOT_IN_ROSDEP = {"python3-mcap-pip", "python3-nidaqmx-pip", "python3-pyarrow-pip", "python3-foxglove-sdk-pip"}
ROSDEP_YAML = ROOT / "tools" / "rosdep.yaml"


def _topic_type_packages() -> set:
    """The packages of every message type of the topic table (s2l_common.topics, ROS-free)."""
    from s2l_common.topics import CLOCK, DIAGNOSTICS, TOPICS

    return {t.type.split("/")[0] for t in [*TOPICS.values(), DIAGNOSTICS, CLOCK]}


#: Run-time dependencies that are no import statement, per package, with the reason.
NOT_IMPORTED = {
    # the topic table names these types: a user of the table (a node, the recorder) needs them
    "s2l_common": _topic_type_packages(),
    # the recorder and the player import each topic's message class from its type name
    # (playback.message_class: importlib on "<pkg>.msg", only for playback.INTERFACE_PACKAGES)
    "s2l_tasks": _topic_type_packages(),
}


def _key(top: str):
    if top in ROS_PACKAGES:
        return top
    return LIBRARY_KEYS.get(top)


def test_every_import_is_mapped_to_a_rosdep_key():
    unknown = sorted({f"{imp.top} ({imp.where})" for pkg in PYTHON_PACKAGES for imp in package_imports(pkg)
                      if imp.top not in sys.stdlib_module_names and _key(imp.top) is None})
    assert not unknown, ("imports with no rosdep key: add them to ROS_PACKAGES or LIBRARY_KEYS (and to "
                         "tools/rosdep.yaml if rosdep does not know the key): " + ", ".join(unknown))


def test_package_xml_declares_exactly_what_the_package_imports():
    problems = []
    for pkg in PYTHON_PACKAGES:
        used = {}
        for imp in package_imports(pkg):
            key = _key(imp.top)
            if key is not None and imp.top != pkg:
                used.setdefault(key, imp.where)
        needed = set(used) | NOT_IMPORTED.get(pkg, set())
        declared = set(declared_dependencies(pkg))
        for key in sorted(needed - declared):
            why = f"imported at {used[key]}" if key in used else "named by type (see NOT_IMPORTED)"
            problems.append(f"{pkg}/package.xml does not declare {key} ({why})")
        for key in sorted(declared - needed):
            problems.append(f"{pkg}/package.xml declares {key}, which {pkg} does not import")
    assert not problems, "\n  ".join(["package.xml dependencies differ from the imports:"] + problems)


def test_keys_unknown_to_rosdep_are_defined_in_the_repository():
    defined = yaml.safe_load(ROSDEP_YAML.read_text())
    assert set(defined) == KEYS_NOT_IN_ROSDEP
    for key, rules in defined.items():
        for os_name in ("debian", "ubuntu"):
            assert rules[os_name]["pip"]["packages"], f"{key}: no pip package for {os_name}"
