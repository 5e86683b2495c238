from setuptools import find_packages, setup

package_name = "hawt_controller"

setup(
    name=package_name,
    version="0.2.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="HAWT FDI team",
    maintainer_email="dev@hawt-fdi.invalid",
    description="PI pitch controller, gain/delay fault injector and the offline closed loop",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": [
            "controller = hawt_controller.controller_node:main",
            "fault_injector = hawt_controller.fault_injector_node:main",
        ],
    },
)
