"""ament_python package state_estimator; its parameter file comes from the repository's config/."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "state_estimator"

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
    description="Contact-aware linear Kalman filter for the base state of a biped.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "state_estimator = state_estimator.estimator_node:main",
            "state_estimator_replay = state_estimator.replay:main",
        ],
    },
)
