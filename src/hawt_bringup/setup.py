from setuptools import find_packages, setup

package_name = "hawt_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="HAWT FDI team",
    maintainer_email="dev@hawt-fdi.invalid",
    description="Launcher, recorder, player, replay and the hawt command",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "hawt = hawt_bringup.cli:main",
            "recorder = hawt_bringup.recorder_node:main",
        ],
    },
)
