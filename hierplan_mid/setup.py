"""ament_python package hierplan_mid; executables install to lib/hierplan_mid for `ros2 run`."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "hierplan_mid"

# Executables, as `ros2 run hierplan_mid <name>`: name -> module:function.
NODES: dict[str, str] = {"rhc_planner": "hierplan_mid.rhc_planner:main"}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="hierplan developers",
    maintainer_email="hierplan@example.com",
    description=Path("package.xml")
    .read_text()
    .split("<description>")[1]
    .split("</description>")[0],
    license="Apache-2.0",
    entry_points={"console_scripts": [f"{name} = {target}" for name, target in NODES.items()]},
)
