"""ament_python package hierplan_vision; executables install to lib/hierplan_vision for `ros2 run`."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "hierplan_vision"

# Executables, as `ros2 run hierplan_vision <name>`: name -> module:function.
NODES: dict[str, str] = {
    "sim_camera": "hierplan_vision.sim_camera:main",
    "localiser": "hierplan_vision.localiser:main",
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
