"""Each package.xml declares what its code imports, and nothing else (issue #23 item 7).

The imports are read with ``ast`` from every Python file of a package (its module tree, its
launch files and scripts), at module level and inside functions (the lazy imports count: they
are what a user of that feature needs). Each imported top-level name is then:

* the package itself or the standard library: nothing to declare;
* a Python library with a rosdep key (rosdistro ``rosdep/python.yaml``: ``python3-numpy`` ...):
  that key as ``<exec_depend>``;
* pip-only (no apt package on Ubuntu 24.04): listed in ``requirements-apt.txt`` and named in a
  comment of the package.xml, never as a key (rosdep would run ``sudo pip``, which PEP 668
  refuses on Ubuntu 24.04);
* otherwise a ROS package, declared under its own name.

Messages the code loads by type name (``stewart_ros.topics.message_class`` over
``SUITE_TOPICS``) count as imports of ``stewart_ros``.
"""
from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PYTHON_PACKAGES = ('stewart_model', 'stewart_ros', 'stewart_control', 'stewart_sim')
WORKSPACE = {*PYTHON_PACKAGES, 'stewart_interfaces'}

#: Import name -> rosdep key (each key checked in ros/rosdistro rosdep/python.yaml, 2026-08).
ROSDEP_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
               'matplotlib': 'python3-matplotlib', 'numba': 'python3-numba',
               'tqdm': 'python3-tqdm', 'pytest': 'python3-pytest',
               'hypothesis': 'python3-hypothesis', 'ruamel': 'python3-ruamel.yaml'}
#: Import name -> its PyPI project in requirements-apt.txt (no apt package on Ubuntu 24.04).
PIP_ONLY = {'rosbags': 'rosbags', 'mcap': 'mcap', 'mcap_ros2': 'mcap-ros2-support',
            'distributed': 'dask', 'dask': 'dask', 'pytest_timeout': 'pytest-timeout'}
#: Imported by the tests and benchmarks only when present (bench/bench_mujoco.py skips).
OPTIONAL = {'mujoco'}


def imported_names(files: list[Path]) -> set[str]:
    """Top-level names of every absolute import in ``files`` (lazy ones included)."""
    names: set[str] = set()
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return names - set(sys.stdlib_module_names)


def package_files(package: str) -> list[Path]:
    """Return the Python files a package installs: module tree, launch files, scripts."""
    base = ROOT / 'src' / package
    files = sorted((base / package).rglob('*.py')) + sorted(base.glob('launch/*.py'))
    files += [p for p in sorted(base.glob('scripts/*'))
              if p.read_text().startswith('#!/usr/bin/env python3')]
    return files


def declared(package: str) -> set[str]:
    """``<depend>`` and ``<exec_depend>`` names of a package.xml."""
    root = ET.parse(ROOT / 'src' / package / 'package.xml').getroot()
    return {e.text.strip() for tag in ('depend', 'exec_depend') for e in root.iter(tag)
            if e.text}


def pip_requirements() -> set[str]:
    """Project names of requirements-apt.txt (extras and markers dropped)."""
    text = (ROOT / 'requirements-apt.txt').read_text()
    return {re.split(r'[\[<>=!~; ]', ln.strip(), maxsplit=1)[0].lower()
            for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith('#')}


def required(package: str) -> tuple[set[str], set[str]]:
    """Return (rosdep keys and ROS packages, pip projects) the package's imports need."""
    names = imported_names(package_files(package)) - {package}
    if package == 'stewart_ros':
        from stewart_ros.topics import SUITE_TOPICS
        names |= {spec.msgtype.split('/')[0] for spec in SUITE_TOPICS.values()}
    keys = {ROSDEP_KEYS.get(n, n) for n in names if n not in PIP_ONLY}
    return keys, {PIP_ONLY[n] for n in names if n in PIP_ONLY}


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_package_xml_declares_exactly_what_the_code_imports(package: str) -> None:
    keys, pip = required(package)
    have = declared(package)
    assert not keys - have, f'{package}/package.xml misses {sorted(keys - have)}'
    assert not have - keys, f'{package}/package.xml declares unused {sorted(have - keys)}'
    missing_pip = pip - pip_requirements()
    assert not missing_pip, f'requirements-apt.txt misses {sorted(missing_pip)}'
    text = (ROOT / 'src' / package / 'package.xml').read_text()
    for project in pip:
        assert project in text, f'{package}/package.xml does not name pip-only {project}'


def test_tests_and_benchmarks_need_nothing_undeclared() -> None:
    names = imported_names(sorted((ROOT / 'test').rglob('*.py'))
                           + sorted((ROOT / 'bench').rglob('*.py')))
    local = {p.stem for p in (ROOT / 'test').rglob('*.py')} | {
        p.stem for p in (ROOT / 'bench').rglob('*.py')} | {'support'}
    everything = set().union(*(declared(p) for p in sorted(WORKSPACE))) | WORKSPACE
    missing = {n for n in names - local - OPTIONAL - WORKSPACE
               if ROSDEP_KEYS.get(n, n) not in everything
               and PIP_ONLY.get(n, '') not in pip_requirements()
               and ROSDEP_KEYS.get(n, '').removeprefix('python3-') not in pip_requirements()}
    assert not missing, f'imported by test/ or bench/, declared nowhere: {sorted(missing)}'


def _requirement_names(path: Path) -> set[str]:
    return {re.split(r'[\[<>=!~; ]', ln.strip(), maxsplit=1)[0].lower()
            for ln in path.read_text().splitlines()
            if ln.strip() and not ln.lstrip().startswith('#')}


def test_apt_requirements_are_the_locked_set() -> None:
    """Hold requirements-apt.txt to requirements.in.

    Every pip name of the apt path is one of requirements.in (its version is locked), and every
    library of requirements.in is covered by apt (a rosdep key) or that file.
    """
    wanted = _requirement_names(ROOT / 'requirements.in')
    pip = pip_requirements()
    assert pip <= wanted, f'not in requirements.in: {sorted(pip - wanted)}'
    apt = {'numpy', 'scipy', 'pyyaml', 'matplotlib'}          # rosdep keys of package.xml
    ros = {n for n in wanted if n.startswith('ros-jazzy-')}   # the apt ROS install itself
    build = {'catkin-pkg', 'colcon-common-extensions', 'setuptools'}   # ros-dev-tools (apt)
    assert wanted - ros - build - apt - pip == set()
    pins = re.compile(r'^([A-Za-z0-9_.\-]+)==(\S+)', flags=re.M)
    locked = dict(pins.findall((ROOT / 'requirements.in').read_text()))
    for name, version in pins.findall((ROOT / 'requirements-apt.txt').read_text()):
        assert locked.get(name) == version, f'{name}=={version}: requirements.in differs'
