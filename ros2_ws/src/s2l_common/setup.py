from setuptools import find_packages, setup

package_name = "s2l_common"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", ["config/fastdds_profile.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="shake2learn developers",
    maintainer_email="s2l@example.com",
    description="What every shake2learn package shares: the topic table, parameter schema, node "
                "entry point, diagnostics and sample blocks.",
    license="Apache-2.0",
    python_requires=">=3.10",
)
