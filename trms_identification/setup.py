"""ament_python package trms_identification (colcon builds it unchanged; pip installs it editable)."""
from glob import glob

from setuptools import find_packages, setup

package_name = "trms_identification"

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
    description="Recording and replay of TRMS experiments as rosbag2, datasets, identification and discrepancy diagnosis.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recorder = trms_identification.nodes.recorder:main",
            "player = trms_identification.nodes.player:main",
            "trms-bag-to-csv = trms_identification.cli:bag_to_csv_main",
            "trms-identify = trms_identification.cli:identify_main",
            "trms-diagnose = trms_identification.diagnosis.cli:main",
        ],
    },
)
