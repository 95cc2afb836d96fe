"""yaml_text: rosbags' ruamel dumps of a bag's metadata and QoS, the same text without ruamel."""
from __future__ import annotations

import random
from pathlib import Path

import pytest
import yaml

from stewart_sim.bags.yaml_text import dump_block_yaml, ruamel_block_yaml

_ROOT = Path(__file__).resolve().parents[2]
_BAGS = sorted((_ROOT / 'bags').glob('*/metadata.yaml'))
_WORD = 'abcXYZ019_/.-;,+():'


def _string(rng: random.Random) -> str:
    """Strings around the emitter's limits: words up to past the line width, resolvable ones."""
    k = rng.random()
    if k < 0.15:
        return rng.choice(['', 'false', 'true', '8.0', '1.0', 'null', '0x1f', '1e3', 'yes',
                           '2001-12-14', '-', '-a', '.5', '...a', 'a b', '+1', '~', 'a:',
                           'a: b', 'package://x/y.yaml', 'Intel(R) Xeon(R) Processor'])
    words = [rng.choice('abcXYZ019_/') + ''.join(rng.choice(_WORD)
                                                for _ in range(rng.randint(0, 30)))
             for _ in range(rng.randint(1, 8 if k < 0.6 else 1))]
    if k > 0.8:
        words = [w * 3 for w in words]           # one word longer than a line
    return ' '.join(words)


def _key(rng: random.Random) -> str:
    return rng.choice('abcs_') + ''.join(rng.choice('abc019_/.-')
                                         for _ in range(rng.randint(0, 40)))


def _value(rng: random.Random, depth: int):
    k = rng.random()
    if depth < 4 and k < 0.2:
        return {_key(rng): _value(rng, depth + 1) for _ in range(rng.randint(0, 4))}
    if depth < 4 and k < 0.3:
        return [rng.choice([{_key(rng): _value(rng, depth + 1)
                             for _ in range(rng.randint(1, 3))},
                            _string(rng), rng.randint(-10**20, 10**20)])
                for _ in range(rng.randint(0, 3))]
    if k < 0.45:
        return rng.randint(-10**20, 10**20)
    if k < 0.5:
        return rng.choice([True, False, None])
    return _string(rng)


@pytest.mark.parametrize('path', _BAGS, ids=[p.parent.name for p in _BAGS])
def test_the_reference_bags_metadata_is_ruamels_text(path) -> None:
    """The committed bags' metadata.yaml (rosbags' text): ours, for the file and the record."""
    text = path.read_text(encoding='utf-8')
    document = yaml.safe_load(text)
    assert dump_block_yaml(document) == text
    info = document['rosbag2_bagfile_information']
    assert dump_block_yaml(info) == ruamel_block_yaml(info)
    qos = info['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles']
    assert dump_block_yaml(qos) == ruamel_block_yaml(qos)


@pytest.mark.parametrize('seed', range(4))
def test_generated_documents_are_ruamels_text_or_refused(seed) -> None:
    """Random documents: our text is ruamel's byte for byte, or None (then ruamel dumps it).

    Folding at spaces past the width, words longer than a line, keys of all lengths, strings
    that resolve to other types (quoted) and ones ruamel quotes otherwise (refused).
    """
    rng = random.Random(seed)
    written = refused = 0
    for _ in range(800):
        doc = {_key(rng): _value(rng, 0) for _ in range(rng.randint(1, 5))}
        if rng.random() < 0.2:
            doc = [{_key(rng): _value(rng, 1) for _ in range(rng.randint(1, 3))}
                   for _ in range(rng.randint(1, 3))]
        ours = dump_block_yaml(doc)
        if ours is None:
            refused += 1
            continue
        assert ours == ruamel_block_yaml(doc), doc
        written += 1
    assert written > 200 and refused > 20       # both branches exercised


@pytest.mark.parametrize('doc', [{'a': 1.5}, {'a': 'x: y'}, {'a': " it's"}, {'a': 'é'},
                                 {'a': [[1]]}, {1: 'a'}, {'a b': 1}, [], {}, 'text'])
def test_what_it_does_not_write_is_refused(doc) -> None:
    assert dump_block_yaml(doc) is None
