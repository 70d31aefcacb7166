"""The package list: the code packages by name, and the shipped maps and scenarios as the
``ldmsim_data`` package, every folder under them (the rest is in pyproject.toml).

Each data folder (a map's, the report templates') is listed as a namespace package so
setuptools installs its files as package data by the globs of pyproject.toml; found here,
a new map needs no edit anywhere.
"""

from setuptools import find_namespace_packages, setup

SKIP = ["*__pycache__*"]


def packages() -> list[str]:
    """Every package of the code and every folder of the shipped data."""
    code = find_namespace_packages(
        include=["sim", "sim.*", "planner", "planner.*", "controllers", "controllers.*"],
        exclude=SKIP,
    )
    data = [
        f"ldmsim_data.{top}" + (f".{sub}" if sub else "")
        for top in ("maps", "scenarios")
        for sub in ["", *find_namespace_packages(where=top, exclude=SKIP)]
    ]
    return sorted(code) + data


if __name__ == "__main__":
    setup(packages=packages())
