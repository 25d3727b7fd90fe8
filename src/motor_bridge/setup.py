"""ament_python package motor_bridge; its parameter file comes from the repository's config/."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "motor_bridge"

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
    description="CAN bridge to MIT mini-cheetah motor controllers (python-can), with a firmware emulator.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "motor_bridge = motor_bridge.bridge_node:main",
            "motor_emulator = motor_bridge.emulator_node:main",
        ],
    },
)
