"""ament_python package trms_bringup (colcon builds it unchanged; pip installs it editable)."""
from glob import glob

from setuptools import find_packages, setup

package_name = "trms_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["data/*.yaml", "data/*.json", "data/*.urdf", "data/params/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob(package_name + "/data/*.yaml")),
        ("share/" + package_name + "/config/params", glob(package_name + "/data/params/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="trms developers",
    maintainer_email="trms-developers@example.com",
    description="Starts the TRMS node graph (simulator, experiment, controllers) and runs the demo.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "open_loop_experiment = trms_bringup.nodes.open_loop:main",
            "trms-demo = trms_bringup.cli.demo:main",
            "trms-experiment = trms_bringup.studies.experiments:main",
            "trms-tune = trms_bringup.cli.tune:main",
            "trms-bringup = trms_bringup.cli.bringup:main",
            "live_view = trms_bringup.nodes.live_view:main",
            "trms-param = trms_bringup.cli.param:main",
            "trms-bag = trms_bringup.cli.bag:main",
            "trms-topic = trms_bringup.cli.topic:main",
            "trms-tune-payoff = trms_bringup.studies.payoff:main",
            "trms-fault-study = trms_bringup.studies.faults:main",
            "trms = trms_bringup.cli:main",
        ],
    },
)
