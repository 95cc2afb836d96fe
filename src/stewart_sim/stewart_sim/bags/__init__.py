"""Bags of the stewart suite: write, read, recover, compare (pure Python, no rclpy); the nodes.

Bags are real rosbag2 bags in the Jazzy layout: a directory holding ``metadata.yaml``
(version 9) and one MCAP file whose channels carry ``cdr`` data, ``ros2msg`` schemas with all
dependencies and the offered QoS profiles. They open with ``ros2 bag info``/``play`` on a
Jazzy install, Foxglove, PlotJuggler, ``rosbags``' ``AnyReader`` and ``mcap`` + ``mcap_ros2``.

Timestamps are integer nanoseconds everywhere (``*_ns``). The *log time* of a message is the
time the recorder stored it under (rosbag2's ``recv_timestamp``); see ``docs/BAGS.md``.

The suite's own types (``stewart_interfaces``) are registered in a rosbags typestore from the
installed ``.msg`` files (found through the ament index), on top of rosbags' Jazzy store.

The helpers are one module per concern, all re-exported here: :mod:`.layout` (version,
QoS values, stamps, :class:`BagError`), :mod:`.write` (:class:`BagWriter`, :class:`RateLimiter`),
:mod:`.read`, :mod:`.recover` (a killed writer's bag), :mod:`.compare` (exact equality). The
nodes are :mod:`.recorder_node` and :mod:`.replay_node` (not imported here: they need rclpy).
"""
import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:   # for type checkers; at run time the names load on first use (below)
    from stewart_ros.types import INTERFACE_PACKAGES, interface_msg_files, make_typestore
    from stewart_sim.bags.compare import PROVENANCE_KEYS, BagDiff, compare_bags_exact
    from stewart_sim.bags.layout import (BAG_VERSION, DEFAULT_CHUNK_SIZE_BYTES,
                                         INFINITE_DURATION, PENDING_CUSTOM_DATA,
                                         STORAGE_PLUGIN, BagError, has_leading_stamp,
                                         qos_from_values, qos_to_values, stamp_ns_from_cdr,
                                         stamps_ns_of_rows)
    from stewart_sim.bags.read import (BagMessage, TopicInfo, bag_custom_data, bag_topics,
                                       mcap_is_complete, read_messages)
    from stewart_sim.bags.recover import (BagComplete, RecoveryReport, ensure_readable,
                                          find_mcap_file, recover_bag, scan_mcap)
    from stewart_sim.bags.write import BagWriter, RateLimiter

__all__ = [
    'BAG_VERSION', 'STORAGE_PLUGIN', 'DEFAULT_CHUNK_SIZE_BYTES', 'INTERFACE_PACKAGES',
    'BagError', 'BagComplete', 'BagWriter', 'BagMessage', 'RecoveryReport', 'TopicInfo',
    'interface_msg_files', 'make_typestore', 'qos_from_values', 'qos_to_values',
    'stamp_ns_from_cdr', 'stamps_ns_of_rows', 'has_leading_stamp', 'read_messages',
    'bag_topics', 'bag_custom_data',
    'find_mcap_file', 'scan_mcap', 'recover_bag', 'RateLimiter', 'INFINITE_DURATION',
    'BagDiff', 'compare_bags_exact', 'PROVENANCE_KEYS', 'ensure_readable', 'PENDING_CUSTOM_DATA',
    'mcap_is_complete',
]

#: The module each public name lives in. Loaded on first use, not on importing the package:
#: the recorder and replay nodes are modules of this package, and their first import
#: (stewart_ros.startup, which makes a stop while importing a clean exit) must run before
#: anything heavy (rosbags, numpy) does.
_HOMES = {
    **dict.fromkeys(('INTERFACE_PACKAGES', 'interface_msg_files', 'make_typestore'),
                    'stewart_ros.types'),
    **dict.fromkeys(('PROVENANCE_KEYS', 'BagDiff', 'compare_bags_exact'), f'{__name__}.compare'),
    **dict.fromkeys(('BAG_VERSION', 'DEFAULT_CHUNK_SIZE_BYTES', 'INFINITE_DURATION',
                     'PENDING_CUSTOM_DATA', 'STORAGE_PLUGIN', 'BagError', 'has_leading_stamp',
                     'qos_from_values', 'qos_to_values', 'stamp_ns_from_cdr',
                     'stamps_ns_of_rows'),
                    f'{__name__}.layout'),
    **dict.fromkeys(('BagMessage', 'TopicInfo', 'bag_custom_data', 'bag_topics',
                     'mcap_is_complete', 'read_messages'), f'{__name__}.read'),
    **dict.fromkeys(('RecoveryReport', 'BagComplete', 'ensure_readable', 'find_mcap_file',
                     'recover_bag', 'scan_mcap'), f'{__name__}.recover'),
    **dict.fromkeys(('BagWriter', 'RateLimiter'), f'{__name__}.write'),
}


def __getattr__(name: str) -> Any:
    """Load a public name from its module on first use (PEP 562)."""
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value
