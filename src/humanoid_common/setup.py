"""ament_python package: contract, robot configuration and launcher (config/ lives at the repo root)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "humanoid_common"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        # The one robot model and every node's parameters, from the repository's config/.
        (f"share/{PACKAGE}/config", sorted(glob("../../config/*.yaml") + glob("../../config/*.xml"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.py"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Humanoid walking stack maintainers",
    maintainer_email="maintainers@example.org",
    description="Interface contract, robot configuration and launcher for the MIT Humanoid stack.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "launch_graph = humanoid_common.launcher:main",
            "run = humanoid_common.run_executable:main",
            "teleop_keyboard = humanoid_common.teleop_keyboard:main",
            "bag_record = humanoid_common.bag_record:main",
            "bag_play = humanoid_common.bag_play:main",
            "bag_recover = humanoid_common.bag_recover:main",
            "walk_demo = humanoid_common.walk_demo:main",
        ],
    },
)
