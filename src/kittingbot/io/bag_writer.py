"""ROS 2 bags written with ``rosbags``: a rosbag2 folder (``metadata.yaml`` + one ``.mcap``, or a
``.db3`` for sqlite3) of CDR messages, schemas embedded (``ros2msg``), MCAP chunks compressed
with zstd — what ``ros2 bag play``, Foxglove and ``rosbags`` read."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime as _QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

from kittingbot.core.errors import InputError
from kittingbot.io.ros_msgs import TYPESTORE, Msg

_NEVER = _QosTime(sec=0, nsec=0)
LATCHED = Qos(
    QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
    _NEVER, _NEVER, QosLiveliness.AUTOMATIC, _NEVER, False,
)  # fmt: skip
"""QoS of topics published once and kept for late subscribers (``/tf_static``, ``/map``)."""


class BagWriter:
    """Writes messages to a new rosbag2 folder ``path`` (``storage`` "mcap" or "sqlite3").

    Log times are in ns of the stamp given to :meth:`write` (robot time); they must not
    decrease. Counts per topic are kept in :attr:`counts`.
    """

    def __init__(self, path: Path, storage: str = "mcap") -> None:
        plugins = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
        if storage not in plugins:
            raise InputError(f"bag storage {storage!r}: use 'mcap' or 'sqlite3'")
        if path.exists():
            raise InputError(f"{path} exists already; a bag is written into a new folder")
        self.path = path
        self._writer = Writer(path, version=9, storage_plugin=plugins[storage])
        if storage == "mcap":
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self._last_ns = 0

    @property
    def file(self) -> Path:
        """The storage file inside the folder (``<name>.mcap`` or ``<name>.db3``)."""
        return next(iter(sorted(self.path.glob(f"{self.path.name}.*"))))

    def write(self, topic: str, msg: Msg, t: float, latched: bool = False) -> None:
        """Serialize ``msg`` (its type from the typestore) to ``topic`` at log time ``t`` s."""
        msgtype = msg.__msgtype__
        conn = self._connections.get(topic)
        if conn is None:
            qos = [LATCHED] if latched else []
            conn = self._writer.add_connection(
                topic, msgtype, typestore=TYPESTORE, offered_qos_profiles=qos
            )
            self._connections[topic] = conn
            self.counts[topic] = 0
        elif conn.msgtype != msgtype:
            raise ValueError(f"topic {topic} carries {conn.msgtype}, not {msgtype}")
        ns = round(t * 1e9)
        if ns < self._last_ns:
            raise ValueError(f"log time {t} s on {topic} is before the last message's")
        self._last_ns = ns
        self._writer.write(conn, ns, TYPESTORE.serialize_cdr(msg, msgtype))
        self.counts[topic] += 1

    def close(self) -> None:
        """Finish the bag (index, summary, ``metadata.yaml``)."""
        self._writer.close()
