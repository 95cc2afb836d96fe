"""Exact comparison of two bags: topics, types, QoS, custom data, per topic (log time, bytes)."""
from __future__ import annotations

import os
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Sequence

from stewart_sim.bags.layout import qos_to_values
from stewart_sim.bags.read import bag_custom_data, bag_topics, read_messages

__all__ = ['PROVENANCE_KEYS', 'BagDiff', 'compare_bags_exact']


#: custom_data keys that say how a bag was made, not what it holds (ignored by default).
PROVENANCE_KEYS = ('stewart/engine',)


@dataclass
class BagDiff:
    """Result of :func:`compare_bags_exact`: empty ``differences`` means identical."""

    topics: dict[str, int] = field(default_factory=dict)    # topic -> messages compared
    differences: list[str] = field(default_factory=list)

    @property
    def identical(self) -> bool:
        """True when every topic, type, QoS, custom datum and message is the same."""
        return not self.differences

    def __str__(self) -> str:
        if self.identical:
            return (f'identical: {sum(self.topics.values())} messages on '
                    f'{len(self.topics)} topics')
        return 'different:\n  ' + '\n  '.join(self.differences[:20])


def compare_bags_exact(bag_a: str | os.PathLike[str], bag_b: str | os.PathLike[str], *,
                       ignore_custom: Sequence[str] = PROVENANCE_KEYS) -> BagDiff:
    """Compare two bags message for message.

    Same topics, types, offered QoS, custom data (but ``ignore_custom``), and per topic the
    same sequence of (log time, CDR bytes).

    The interleaving of *different* topics at one log time is not compared: it is the order in
    which a transport delivered them, not part of any topic's content (readers sort by time).
    """
    diff = BagDiff()
    ta, tb = bag_topics(bag_a), bag_topics(bag_b)
    if set(ta) != set(tb):
        diff.differences.append(f'topics: only in A {sorted(set(ta) - set(tb))}, only in B '
                                f'{sorted(set(tb) - set(ta))}')
    for topic in sorted(set(ta) & set(tb)):
        a, b = ta[topic], tb[topic]
        if a.msgtype != b.msgtype:
            diff.differences.append(f'{topic}: type {a.msgtype} vs {b.msgtype}')
        if [qos_to_values(q) for q in a.offered_qos] != [qos_to_values(q) for q in b.offered_qos]:
            diff.differences.append(f'{topic}: offered QoS {a.offered_qos} vs {b.offered_qos}')
    ca = {k: v for k, v in bag_custom_data(bag_a).items() if k not in ignore_custom}
    cb = {k: v for k, v in bag_custom_data(bag_b).items() if k not in ignore_custom}
    if ca != cb:
        keys = sorted(k for k in set(ca) | set(cb) if ca.get(k) != cb.get(k))
        diff.differences.append(f'custom_data differs in {keys}')
    common = sorted(set(ta) & set(tb))
    seq_a: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    seq_b: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    for bag, seq in ((bag_a, seq_a), (bag_b, seq_b)):
        for m in read_messages(bag, common, raw=True):
            seq[m.topic].append((m.log_time_ns, bytes(m.raw or b'')))
    for topic in common:
        a_msgs, b_msgs = _sorted_stable(seq_a[topic]), _sorted_stable(seq_b[topic])
        diff.topics[topic] = min(len(a_msgs), len(b_msgs))
        if len(a_msgs) != len(b_msgs):
            diff.differences.append(f'{topic}: {len(a_msgs)} vs {len(b_msgs)} messages')
        for i, (x, y) in enumerate(zip(a_msgs, b_msgs)):
            if x != y:
                what = 'log time' if x[0] != y[0] else 'bytes'
                diff.differences.append(f'{topic}: message {i} differs in {what} (log times '
                                        f'{x[0]} / {y[0]} ns)')
                break
    return diff


def _sorted_stable(messages: list[tuple[int, bytes]]) -> list[tuple[int, bytes]]:
    """Return the messages in log-time order, keeping the written order of equal times.

    A reader merging chunks may hand equal times of one topic back in either order.
    """
    return [m for _, m in sorted(enumerate(messages), key=lambda im: (im[1][0], im[0]))]
