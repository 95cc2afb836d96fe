"""The YAML text rosbags writes for a bag's metadata and QoS, without ruamel's pure-Python emitter.

rosbags 0.11 dumps ``metadata.yaml`` (twice: the file, and the MCAP metadata record) and each
connection's offered QoS with ``ruamel.yaml`` ``YAML(typ='safe')``, block style. Without
ruamel's C extension (not installed here) that is ≈ 12 pure-Python dumps per bag, ≈ 65 ms:
a fifth of a run of the in-process engine. :func:`dump_block_yaml` writes the same text for
the documents those dumps see — mappings with plain keys (sorted, as ruamel's safe
representer sorts them), lists, ``str``, ``int``, ``bool`` and ``None`` — following ruamel's
emitter (indent 2, sequences at their mapping's indent, line width 80, its rules for folding a
plain scalar at a space and for putting a word that does not fit on a line of its own). A
document with anything else — another type, a string ruamel would quote other than in single
quotes without a space, a key that is not a short plain word — gives None, and the caller
dumps it with ruamel. ``test/bags/test_yaml_text.py`` holds the text to ruamel's byte for
byte on the suite's bags and on generated documents.
"""
from __future__ import annotations

import re
from functools import lru_cache
from typing import Any, List, Optional

from ruamel.yaml.nodes import ScalarNode
from ruamel.yaml.resolver import VersionedResolver

__all__ = ['dump_block_yaml', 'ruamel_block_yaml']

#: ruamel's default line width (``best_width``) and indent.
_WIDTH = 80
_INDENT = 2
#: Keys written plain here: a simple key ruamel writes as it is (letters, digits, ``_/.-``).
_KEY = re.compile(r'[A-Za-z_][A-Za-z0-9_/.\-]{0,100}\Z')
#: Strings written plain (when they resolve to ``str``): words of these characters separated
#: by single spaces, a letter, digit, ``_`` or ``/`` first (not one of ruamel's indicators,
#: nor ``...``), no ``:`` before a space or at the end (``package://`` is plain).
_PLAIN = re.compile(r'[A-Za-z0-9_/][A-Za-z0-9_/.\-;,+():]*( [A-Za-z0-9_/.\-;,+():]+)*\Z')
#: Strings single-quoted (when they resolve to another type): no space, no quote.
_QUOTED = re.compile(r'[A-Za-z0-9_/.\-;,+():~]*\Z')
_STR_TAG = 'tag:yaml.org,2002:str'
_RESOLVER = VersionedResolver()


@lru_cache(maxsize=4096)
def _resolves_to_str(text: str) -> bool:
    """Return True when ruamel reads ``text`` written plain back as a string."""
    return _RESOLVER.resolve(ScalarNode, text, (True, False)) == _STR_TAG


class _Unsupported(Exception):
    """The document holds something this emitter does not write as ruamel would."""


class _Emitter:
    """The text so far and its current column (ruamel's ``column``)."""

    def __init__(self) -> None:
        self.parts: List[str] = []
        self.column = 0

    def write(self, text: str) -> None:
        self.parts.append(text)
        self.column += len(text)

    def newline(self, indent: int) -> None:
        """Start a new line as ruamel's ``write_indent``: a break, then ``indent`` spaces."""
        self.parts.append('\n' + ' ' * indent)
        self.column = indent

    def scalar(self, value: Any, indent: int) -> None:
        """Write a scalar after ``key:`` or ``-`` (``indent``: ruamel's, for a continuation)."""
        if value is None:
            self.plain('null', indent)
        elif isinstance(value, bool):
            self.plain('true' if value else 'false', indent)
        elif type(value) is int:
            self.plain(str(value), indent)
        elif type(value) is str:
            self.string(value, indent)
        else:
            raise _Unsupported(type(value).__name__)

    def string(self, text: str, indent: int) -> None:
        if _resolves_to_str(text):
            if not _PLAIN.match(text) or ': ' in text or text.endswith(':'):
                raise _Unsupported(text)
            self.plain(text, indent)
        elif _QUOTED.match(text):
            self.write(" '" + text + "'")
        else:
            raise _Unsupported(text)

    def plain(self, text: str, indent: int) -> None:
        """Write words separated by single spaces as ruamel's ``write_plain`` (no breaks)."""
        self.write(' ')
        for i, word in enumerate(text.split(' ')):
            if i:
                if self.column >= _WIDTH:        # fold at this space
                    self.newline(indent)
                else:
                    self.write(' ')
            if len(word) + self.column > _WIDTH and self.column > indent:
                self.newline(indent)             # a word too long gets a line of its own
            self.write(word)

    def mapping(self, mapping: dict, indent: int, inline: bool) -> None:
        """Write a block mapping's entries at ``indent`` (``inline``: the first after ``- ``)."""
        for i, key in enumerate(sorted(mapping)):
            if not (type(key) is str and _KEY.match(key) and _resolves_to_str(key)):
                raise _Unsupported(repr(key))
            if i or not inline:
                self.newline(indent)
            self.write(key + ':')
            self.value(mapping[key], indent)

    def sequence(self, items: list, indent: int) -> None:
        """Write a block sequence's items at ``indent`` (``- `` at its mapping's indent)."""
        for item in items:
            self.newline(indent)
            self.write('-')
            if isinstance(item, dict) and item:
                self.write(' ')
                self.mapping(item, indent + _INDENT, inline=True)
            elif isinstance(item, (dict, list)):
                raise _Unsupported('a list or empty mapping in a list')
            else:
                self.scalar(item, indent + _INDENT)

    def value(self, value: Any, indent: int) -> None:
        """Write the value of an entry of a mapping at ``indent``."""
        if isinstance(value, dict):
            if value:
                self.mapping(value, indent + _INDENT, inline=False)
            else:
                self.write(' {}')
        elif isinstance(value, list):
            if value:
                self.sequence(value, indent)
            else:
                self.write(' []')
        else:
            self.scalar(value, indent + _INDENT)


def dump_block_yaml(document: dict | list) -> Optional[str]:
    """Return the text ``YAML(typ='safe')``, ``default_flow_style = False`` dumps, or None.

    None when the document holds what this emitter does not write (see the module
    docstring); then dump it with :func:`ruamel_block_yaml`.
    """
    out = _Emitter()
    try:
        if isinstance(document, dict) and document:
            out.mapping(document, 0, inline=True)
        elif isinstance(document, list) and document and \
                all(isinstance(item, dict) and item for item in document):
            out.sequence(document, 0)
            out.parts[0] = out.parts[0].lstrip('\n')
        else:
            return None
    except _Unsupported:
        return None
    return ''.join(out.parts) + '\n'


def ruamel_block_yaml(document: Any) -> str:
    """Return what rosbags' dumps write: ``YAML(typ='safe')``, no flow style."""
    from io import StringIO

    from ruamel.yaml import YAML

    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    stream = StringIO()
    yaml.dump(document, stream)
    return stream.getvalue()
