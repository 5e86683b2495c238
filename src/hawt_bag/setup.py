from setuptools import find_packages, setup

package_name = "hawt_bag"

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
    description="rosbag2-compatible MCAP bag writer, reader and metadata, and CDR encoding (no rclpy)",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": [],
    },
)
