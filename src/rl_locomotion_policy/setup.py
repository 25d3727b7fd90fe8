"""ament_python package rl_locomotion_policy; its parameter file comes from the repository's config/."""

import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "rl_locomotion_policy"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob(f"../../config/{PACKAGE}*.yaml"))),
        # the committed, trained policy and its training record (files only: eval/ holds figures)
        (f"share/{PACKAGE}/policies/walk", sorted(p for p in glob("policies/walk/*") if os.path.isfile(p))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Humanoid walking stack maintainers",
    maintainer_email="maintainers@example.org",
    description="RL step-tracking policy: training environment, PPO training, export and the runtime policy node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "policy = rl_locomotion_policy.policy_node:main",
            "train = rl_locomotion_policy.train:main",
            "evaluate = rl_locomotion_policy.evaluate:main",
        ],
    },
)
