"""The suite's message types for pure-Python (de)serialisation: a rosbags typestore.

rosbags' Jazzy store plus ``stewart_interfaces`` registered from its installed ``.msg`` files
(found through the ament index), so bags carry our schemas and :func:`canonical_cdr` can
serialise any suite message with deterministic (zero) padding.
"""
from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from stewart_model.errors import StewartError

__all__ = ['INTERFACE_PACKAGES', 'InterfaceError', 'interface_msg_files', 'make_typestore',
           'canonical_cdr']

INTERFACE_PACKAGES = ('stewart_interfaces',)


class InterfaceError(StewartError):
    """An interface package or message type cannot be found."""


def interface_msg_files(package: str) -> list[Path]:
    """Return the installed ``.msg`` files of an interface package (ament index share dir).

    Raises
    ------
    InterfaceError
        If the package is not in the ament index or has no ``msg/*.msg``.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        share = Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise InterfaceError(f"Interface package '{package}' not found in the ament index "
                             f"(AMENT_PREFIX_PATH={os.environ.get('AMENT_PREFIX_PATH', '')!r}); "
                             'source tools/env.sh') from None
    files = sorted((share / 'msg').glob('*.msg'))
    if not files:
        raise InterfaceError(f'No .msg files in {share / "msg"}')
    return files


@lru_cache(maxsize=None)
def make_typestore(packages: tuple[str, ...] = INTERFACE_PACKAGES) -> Any:
    """Return rosbags' Jazzy typestore with ``packages``' messages registered from their .msg.

    Parameters
    ----------
    packages
        Interface packages to register (default: ``stewart_interfaces``).

    Returns
    -------
    rosbags.typesys.store.Typestore
        Cached per ``packages``; do not register further types on it.
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for package in packages:
        for path in interface_msg_files(package):
            types.update(get_types_from_msg(path.read_text(encoding='utf-8'),
                                            f'{package}/msg/{path.stem}'))
    store.register(types)
    return store


def canonical_cdr(msg: Any) -> bytes:
    """CDR bytes of an rclpy message object with every padding byte zero.

    ``rclpy.serialization.serialize_message`` leaves alignment padding uninitialised (whatever
    was in memory), so the same message serialises to different bytes from run to run; bags
    must not depend on that. The message goes through rosbags' serialiser, which writes zeros,
    and is zero-padded to a whole 4-byte word, as a DDS reader receives it.
    Used for the rare messages (statuses, markers); the per-step ones are encoded by
    :mod:`stewart_ros.wire` directly.
    """
    from rclpy.serialization import serialize_message

    store = make_typestore()
    msgtype = type(msg).__module__.split('.')[0] + '/msg/' + type(msg).__name__
    data = serialize_message(msg)
    out = bytes(store.serialize_cdr(store.deserialize_cdr(data, msgtype), msgtype))
    return out + b'\x00' * ((-len(out)) % 4)   # whole 4-byte words, as DDS delivers them
