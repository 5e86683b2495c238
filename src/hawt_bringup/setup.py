from setuptools import find_packages, setup

package_name = "hawt_bringup"

setup(
    name=package_name,
    version="0.2.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", ["launch/hawt.launch.py"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="HAWT FDI team",
    maintainer_email="dev@hawt-fdi.invalid",
    description="The hawt command: launcher, MCAP recorder and player, and the Jazzy launch file",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": [
            "hawt = hawt_bringup.cli:main",
            "recorder = hawt_bringup.recorder_node:main",
        ],
    },
)
