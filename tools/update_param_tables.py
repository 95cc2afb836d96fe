#!/usr/bin/env python3
"""Write each node's parameter table (from its `Param` table) into the docs between markers.

    <!-- params:NODE:begin --> ... <!-- params:NODE:end -->

Run after changing a node's parameters (`source tools/env.sh && python
tools/update_param_tables.py`); `test/ws/test_docs_params.py` fails while a table is stale.
"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def tables() -> dict[str, str]:
    """NODE -> its Markdown parameter table."""
    from stewart_control.controller import ControllerConfig
    from stewart_control.controller_node import NODE_PARAMETERS, config_parameters
    from stewart_model import default_params
    from stewart_ros.params import markdown_table
    from stewart_sim import plant_node, recorder_node, replay_node, trajectory_node

    controller = NODE_PARAMETERS + config_parameters(
        ControllerConfig.from_params(default_params()))
    return {'plant': markdown_table(plant_node.PARAMETERS),
            'controller': markdown_table(controller),
            'trajectory': markdown_table(trajectory_node.PARAMETERS),
            'recorder': markdown_table(recorder_node.PARAMETERS),
            'replay': markdown_table(replay_node.PARAMETERS)}


def render(text: str, generated: dict[str, str]) -> str:
    """``text`` with every marked table replaced by the generated one."""
    for node, table in generated.items():
        begin, end = f'<!-- params:{node}:begin -->', f'<!-- params:{node}:end -->'
        if begin in text and end in text:
            head, rest = text.split(begin, 1)
            _, tail = rest.split(end, 1)
            text = f'{head}{begin}\n{table}\n{end}{tail}'
    return text


def main() -> int:
    generated = tables()
    for path in sorted((ROOT / 'docs').glob('*.md')) + sorted(ROOT.glob('src/*/README.md')):
        old = path.read_text(encoding='utf-8')
        new = render(old, generated)
        if new != old:
            path.write_text(new, encoding='utf-8')
            print(f'updated {path.relative_to(ROOT)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
