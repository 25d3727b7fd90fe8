"""ament_python package mujoco_sim_bridge; its parameter file comes from the repository's config/."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "mujoco_sim_bridge"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob(f"../../config/{PACKAGE}*.yaml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Humanoid walking stack maintainers",
    maintainer_email="maintainers@example.org",
    description="MuJoCo simulation of the MIT Humanoid with the 1 kHz joint PD loop, behind the hardware bridge's interface.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_bridge = mujoco_sim_bridge.sim_node:main",
            "render = mujoco_sim_bridge.render:main",
        ],
    },
)
