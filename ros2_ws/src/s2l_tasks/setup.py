from glob import glob

from setuptools import find_packages, setup

package_name = "s2l_tasks"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="shake2learn developers",
    maintainer_email="s2l@example.com",
    description="Sequencer, motion primitives, recording/replay, the demo, the paper's experiments and the "
                "simulated rig's calibration for shake2learn.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            "s2l-demo = s2l_tasks.demo:main",
            "sequencer_node = s2l_tasks.sequencer_node:main",
            "recorder = s2l_tasks.recorder_node:main",
            "player = s2l_tasks.player_node:main",
            "s2l_viz = s2l_tasks.viz_node:main",
            "s2l-bag = s2l_tasks.bagtool:main",
            "s2l-graph = s2l_tasks.graph:main",
            # the real rig's workflow from a shell (rclpy action clients; no ros2 CLI needed)
            "s2l-collect = s2l_tasks.collect_cli:main",
            "s2l-regrasp = s2l_tasks.regrasp_cli:main",
            "s2l-topic = s2l_tasks.topic_cli:main",
            # the rig's command line with its calibration, and the paper's report (both need the
            # rig and the readout): the CLI names of the layers below, provided from here
            "s2l-sim = s2l_tasks.sim_cli:main",
            "s2l-paper = s2l_tasks.paper.cli:main",
        ],
    },
)
