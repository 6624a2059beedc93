"""ament_python package trms_control (colcon builds it unchanged; pip installs it editable)."""
from glob import glob

from setuptools import find_packages, setup

package_name = "trms_control"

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
    description="IOPID and FOPID controllers for pitch and yaw: fractional operators, controller law, metrics, tuning, nodes.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller = trms_control.nodes.controller:main",
            "setpoint_generator = trms_control.nodes.setpoint_generator:main",
            "trms-thesis-table = trms_control.thesis_table:main",
            "trms-tune-study = trms_control.study:main",
            "trms-tune-nonlinear = trms_control.nonlinear_tuning:main",
        ],
    },
)
