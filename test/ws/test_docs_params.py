"""The parameter and topic tables in the docs are generated (tools/update_param_tables.py)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_every_marked_parameter_table_is_current() -> None:
    spec = importlib.util.spec_from_file_location('update_param_tables',
                                                  ROOT / 'tools' / 'update_param_tables.py')
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    generated = tool.tables()
    seen = set()
    for path in sorted((ROOT / 'docs').glob('*.md')) + sorted(ROOT.glob('src/*/README.md')):
        text = path.read_text(encoding='utf-8')
        for marker in generated:
            if f'<!-- {marker}:begin -->' in text:
                seen.add(marker)
        assert tool.render(text, generated) == text, (
            f'{path.relative_to(ROOT)}: a generated table is stale; run '
            'python tools/update_param_tables.py')
    assert seen == set(generated)          # every table is documented somewhere
