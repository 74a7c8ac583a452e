from glob import glob

from setuptools import find_packages, setup

package_name = "s2l_drivers"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.txt")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="shake2learn developers",
    maintainer_email="s2l@example.com",
    description="Hardware drivers and the MuJoCo simulated rig for shake2learn.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            # executables are installed to lib/s2l_drivers (setup.cfg): `ros2 run s2l_drivers <exe>`
            "servo_driver = s2l_drivers.servo_driver_node:main",
            "daq_driver = s2l_drivers.daq_driver_node:main",
            "camera_tracker = s2l_drivers.camera_tracker_node:main",
            "rig_sim = s2l_drivers.rig_sim_node:main",
            "s2l-track = s2l_drivers.track_video:main",
        ],
    },
)
