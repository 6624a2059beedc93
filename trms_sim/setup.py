"""ament_python package trms_sim (colcon builds it unchanged; pip installs it editable)."""
from glob import glob

from setuptools import find_packages, setup

package_name = "trms_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["data/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob(package_name + "/data/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="trms developers",
    maintainer_email="trms-developers@example.com",
    description="Nonlinear TRMS model (Feedback 33-220), fixed-step and batch simulation, and the simulator node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "simulator = trms_sim.nodes.simulator:main",
            "bridge = trms_sim.nodes.bridge:main",
            "trms-rig-emulator = trms_sim.emulator:main",
            "trms-udp-proxy = trms_sim.udp_proxy:main",
            "trms-open-loop-figures = trms_sim.figures:main",
        ],
    },
)
