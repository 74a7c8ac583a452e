from setuptools import find_packages, setup

package_name = "s2l_inference"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="shake2learn developers",
    maintainer_email="s2l@example.com",
    description="Readout core, inference node and offline training for shake2learn.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            "inference_node = s2l_inference.inference_node:main",
            "s2l-train = s2l_inference.offline.train:main",
        ],
    },
)
