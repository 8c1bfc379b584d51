"""Ships ``diagrams/`` (the scenario files) inside the wheel as ``tiltquad_drake/diagrams``.

Everything else is in ``pyproject.toml``; only this mapping of a top-level folder into the
package needs code, because ``packages.find`` cannot list a folder outside the package.
"""

from setuptools import find_packages, setup

setup(
    packages=[
        *find_packages(include=["tiltquad_drake", "tiltquad_drake.*"]),
        "tiltquad_drake.diagrams",
    ],
    package_dir={"tiltquad_drake.diagrams": "diagrams"},
    package_data={"tiltquad_drake.diagrams": ["*.yaml", "*.dot"]},
)
