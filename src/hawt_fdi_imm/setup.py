from setuptools import find_packages, setup

package_name = "hawt_fdi_imm"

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
    description="Interacting multiple-model FDI of pitch actuator gain and delay faults",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "imm_estimator = hawt_fdi_imm.imm_node:main",
        ],
    },
)
