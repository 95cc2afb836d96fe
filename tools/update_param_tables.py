#!/usr/bin/env python3
"""Write each node's parameter and topic tables into the docs between markers.

    <!-- params:NODE:begin --> ... <!-- params:NODE:end -->    (the node's `Param` table)
    <!-- topics:NODE:begin --> ... <!-- topics:NODE:end -->    (stewart_ros.topics.SUITE_TOPICS)

Run after changing a node's parameters (`source tools/env.sh && python
tools/update_param_tables.py`); `test/ws/test_docs_params.py` fails while a table is stale.
"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _qos_summary(qos: object) -> str:
    """``reliable, transient local, keep last 64`` from a QoSProfile."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
    rel = {ReliabilityPolicy.RELIABLE: 'reliable',
           ReliabilityPolicy.BEST_EFFORT: 'best effort'}.get(qos.reliability, str(qos.reliability))
    dur = {DurabilityPolicy.VOLATILE: 'volatile',
           DurabilityPolicy.TRANSIENT_LOCAL: 'transient local'}.get(qos.durability,
                                                                     str(qos.durability))
    hist = (f'keep last {qos.depth}' if qos.history == HistoryPolicy.KEEP_LAST
            else 'keep all')
    return f'{rel}, {dur}, {hist}'


def topic_table(publisher: str) -> str:
    """Markdown table of the suite topics ``publisher`` publishes."""
    from stewart_ros.topics import SUITE_TOPICS
    rows = ['| topic | type | QoS offered | role |', '|---|---|---|---|']
    for name, spec in SUITE_TOPICS.items():
        if spec.publisher == publisher:
            rows.append(f'| `{name}` | `{spec.msgtype}` | {_qos_summary(spec.qos)} | '
                        f'{spec.role} |')
    return '\n'.join(rows)


def tables() -> dict[str, str]:
    """Marker name (``params:NODE``, ``topics:NODE``) -> its Markdown table."""
    from stewart_control.controller import ControllerConfig
    from stewart_control.controller_node import NODE_PARAMETERS, config_parameters
    from stewart_model import default_params
    from stewart_ros.params import markdown_table
    from stewart_sim.bags import recorder_node, replay_node
    from stewart_sim.plant import node as plant_node
    from stewart_sim.trajectory import node as trajectory_node

    controller = NODE_PARAMETERS + config_parameters(
        ControllerConfig.from_params(default_params()))
    generated = {'params:plant': markdown_table(plant_node.PARAMETERS),
                 'params:controller': markdown_table(controller),
                 'params:trajectory': markdown_table(trajectory_node.PARAMETERS),
                 'params:recorder': markdown_table(recorder_node.PARAMETERS),
                 'params:replay': markdown_table(replay_node.PARAMETERS)}
    for node in ('plant', 'controller', 'trajectory'):
        generated[f'topics:{node}'] = topic_table(node)
    return generated


def render(text: str, generated: dict[str, str]) -> str:
    """``text`` with every marked table replaced by the generated one."""
    for marker, table in generated.items():
        begin, end = f'<!-- {marker}:begin -->', f'<!-- {marker}:end -->'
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
