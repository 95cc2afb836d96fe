"""stewart_model must not import rclpy (house style rule 1)."""

from __future__ import annotations

import ast
from pathlib import Path

import stewart_model

PKG_DIR = Path(stewart_model.__file__).resolve().parent


def _imported_roots(path: Path) -> set:
    tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split('.')[0])
    return roots


def test_package_has_modules():
    assert len(list(PKG_DIR.glob('*.py'))) >= 5


def test_no_module_imports_rclpy():
    offenders = [p.name for p in sorted(PKG_DIR.rglob('*.py'))
                 if {'rclpy', 'rclpy_message_converter'} & _imported_roots(p)]
    assert offenders == [], f'modules importing rclpy: {offenders}'


def test_detector_catches_rclpy(tmp_path):
    bad = tmp_path / 'bad.py'
    bad.write_text('def f():\n    from rclpy.node import Node\n    return Node\n')
    assert 'rclpy' in _imported_roots(bad)
