r"""Rewrite a text in a committed bag's provenance, without touching any message.

The reference bags' ``custom_data`` named the platform file by the install path of the
machine that recorded them (issue #23). ``custom_data`` lives twice in a bag: in
``metadata.yaml`` and in the MCAP's ``rosbag2`` Metadata record (the serialized metadata).
This tool replaces the text in both and writes every other MCAP record back byte for byte:
the header, the chunks (all messages), the message indexes, schemas, channels and statistics;
only the offsets that follow the Metadata record (metadata index length, summary offsets,
footer) move by the change of its length. It checks first that reading and writing the file
unchanged gives the same bytes::

    python tools/rewrite_bag_provenance.py bags/heave_300mm \
        PREFIX/install/stewart_model/share/stewart_model/ package://stewart_model/

Then ``compare_bags_exact(old, new, ignore_custom=(...the keys changed...))`` says identical.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

import mcap.records as records
from mcap.data_stream import RecordBuilder
from mcap.stream_reader import StreamReader

MAGIC = b'\x89MCAP0\r\n'


def _bytes(record: Any) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return bytes(builder.end())


def _serialize(items: list[Any]) -> bytes:
    return MAGIC + b''.join(_bytes(r) for r in items) + MAGIC


def replace_text(text: str, old: str, new: str) -> str:
    """Return ``text`` with ``old`` replaced by ``new``, a YAML line wrap before it undone."""
    # The YAML dumper wrapped the long value onto a line of its own; the short one fits.
    text = re.sub(r': ?\n[ ]+' + re.escape(old), ': ' + new, text)
    return text.replace(old, new)


def rewrite_mcap(data: bytes, path: Path, old: str, new: str) -> bytes:
    """Return the MCAP ``data`` (read from ``path``) with ``old`` -> ``new`` in its metadata."""
    with open(path, 'rb') as stream:
        items = list(StreamReader(stream, skip_magic=False, emit_chunks=True).records)
    if _serialize(items) != data:
        raise SystemExit(f'{path}: reading and writing it back does not give the same bytes')
    meta = next(r for r in items if isinstance(r, records.Metadata))
    changed = records.Metadata(name=meta.name, metadata={
        k: replace_text(v, old, new) for k, v in meta.metadata.items()})
    delta = len(_bytes(changed)) - len(_bytes(meta))
    out: list[Any] = []
    for r in items:
        if r is meta:
            r = changed
        elif isinstance(r, records.MetadataIndex) and r.name == meta.name:
            r = records.MetadataIndex(offset=r.offset, length=r.length + delta, name=r.name)
        elif isinstance(r, records.SummaryOffset):
            r = records.SummaryOffset(group_opcode=r.group_opcode,
                                      group_start=r.group_start + delta,
                                      group_length=r.group_length)
        elif isinstance(r, records.Footer):
            if r.summary_crc:
                raise SystemExit(f'{path}: has a summary CRC, which this tool does not redo')
            r = records.Footer(summary_start=r.summary_start + delta,
                               summary_offset_start=r.summary_offset_start + delta,
                               summary_crc=0)
        out.append(r)
    return _serialize(out)


def main(argv: list[str]) -> int:
    """Rewrite ``BAG OLD NEW``: metadata.yaml and the MCAP's Metadata record."""
    if len(argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    bag, old, new = Path(argv[0]), argv[1], argv[2]
    mcap_path = bag / 'bag.mcap'
    data = mcap_path.read_bytes()
    mcap_path.write_bytes(rewrite_mcap(data, mcap_path, old, new))
    meta = bag / 'metadata.yaml'
    meta.write_text(replace_text(meta.read_text(encoding='utf-8'), old, new), encoding='utf-8')
    print(f'{bag}: {len(data)} -> {mcap_path.stat().st_size} bytes')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
