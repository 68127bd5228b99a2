"""ament_python package hierplan_terk_bridge; executables install to lib/hierplan_terk_bridge for `ros2 run`."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "hierplan_terk_bridge"

# Executables, as `ros2 run hierplan_terk_bridge <name>`: name -> module:function.
NODES: dict[str, str] = {
    "terk_bridge": "hierplan_terk_bridge.terk_bridge:main",
    "qwerk_emulator": "hierplan_terk_bridge.qwerk_emulator:main",
    "safety_filter": "hierplan_terk_bridge.safety_filter:main",
}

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
