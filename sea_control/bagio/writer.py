"""rosbag2 (v9, MCAP) writer of serialised messages: see :mod:`sea_control.bagio`."""
from __future__ import annotations

import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple, Union

import yaml
from mcap.writer import CompressionType, Writer as McapWriter

from sea_control.bagio.common import PARAMS_METADATA, BagError, _Dumper, _INF

def qos_v9(qos: Mapping[str, Any]) -> Dict[str, Any]:
    """A rosbag2 v9 ``offered_qos_profiles`` entry from a partial dict (history, depth, reliability, durability)."""
    return {
        "history": str(qos.get("history", "keep_last")),
        "depth": int(qos.get("depth", 10)),
        "reliability": str(qos.get("reliability", "reliable")),
        "durability": str(qos.get("durability", "volatile")),
        "deadline": dict(_INF), "lifespan": dict(_INF), "liveliness": "automatic",
        "liveliness_lease_duration": dict(_INF), "avoid_ros_namespace_conventions": False,
    }


_TYPESTORE = None


def _msgdef(msgtype: str) -> Tuple[str, str]:
    """(ros2msg definition text, RIHS01 hash) of a common_interfaces type, from rosbags' Jazzy typestore."""
    global _TYPESTORE
    from rosbags.typesys import Stores, get_typestore
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    try:
        text, _ = _TYPESTORE.generate_msgdef(msgtype, ros_version=2)
        return text, _TYPESTORE.hash_rihs01(msgtype)
    except Exception as e:  # rosbags raises several types for unknown names
        raise BagError(f"message type {msgtype!r} is unknown: expected a ROS 2 Jazzy common_interfaces type ({e})") from None


@dataclass
class _Topic:
    name: str
    msgtype: str
    qos: Dict[str, Any]
    channel_id: int
    digest: str
    count: int = 0


class BagWriter:
    """rosbag2 (v9, MCAP) writer of serialised messages, flushed on a timer, never lost on an exception.

    Use ``open()`` then ``try: ... finally: close()``: :meth:`close` always
    finishes the file (unlike ``with rosbags.Writer(...)``, which aborts it on
    any exception or Ctrl-C).

    A failed write (disk full, file size limit, I/O error) does not take the
    bag with it: the first ``OSError`` puts the writer in a failed state,
    :attr:`error` says what, where and what survived, every later
    :meth:`write` raises :class:`BagError` with that reason (and counts the
    message in :attr:`lost`), flushes stop, and :meth:`close` still closes the
    file and writes ``metadata.yaml`` (with ``custom_data["sea_control.write_error"]``)
    without raising. The MCAP file then holds every chunk flushed before the
    error, which :class:`BagReader` recovers (no summary, ``recovery.complete``
    false).

    Parameters
    ----------
    path : str or Path
        Bag directory to create (must not exist).
    chunk_size : int
        MCAP chunk size in bytes (a SIGKILL loses at most the open chunk).
    flush_period_s : float
        Flush period [s]: the open chunk is closed and the file flushed at the first
        write (or :meth:`maybe_flush` call) once the last flush is this old.
    compression : {"zstd", "lz4", "none"}
        Per-chunk compression.
    """

    def __init__(self, path: Union[str, Path], *, chunk_size: int = 64 * 1024, flush_period_s: float = 0.025,
                 compression: str = "zstd") -> None:
        self.path = Path(path)
        self.mcap_path = self.path / f"{self.path.name}.mcap"
        self.chunk_size = int(chunk_size)
        self.flush_period_s = float(flush_period_s)
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in comp:
            raise BagError(f"compression {compression!r} is not supported: expected one of zstd, lz4, none")
        self._compression = comp[compression]
        self._topics: Dict[str, _Topic] = {}
        self._by_cid: Dict[int, _Topic] = {}  # channel id -> topic (write() looks it up per message)
        self._schemas: Dict[str, int] = {}
        self._params: Dict[str, Dict[str, Any]] = {}
        self._mcap: Optional[McapWriter] = None
        self._file: Any = None
        self._lock = threading.Lock()
        self._t_first: Optional[int] = None
        self._t_last = 0
        self._last_flush = time.monotonic()
        self._last_meta = self._last_flush
        #: metadata.yaml is rewritten with the counts so far at most this often [s] (it costs ~10 ms)
        self.metadata_period_s = 2.0
        self.custom_data: Dict[str, str] = {}
        #: the first write failure (None while every write succeeded), and the messages lost since
        self.error: Optional[str] = None
        self.lost = 0

    # -- life cycle -------------------------------------------------------
    def open(self) -> "BagWriter":
        """Create the bag directory and start the MCAP file; raises BagError if it exists."""
        try:
            self.path.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            raise BagError(f"bag {self.path} exists already: expected a new directory (not overwriting)") from None
        self._file = open(self.mcap_path, "wb")
        self._mcap = McapWriter(self._file, chunk_size=self.chunk_size, compression=self._compression)
        self._mcap.start(profile="ros2", library="sea_control.bagio")
        self._write_metadata_yaml()
        return self

    @property
    def is_open(self) -> bool:
        return self._mcap is not None

    def close(self) -> None:
        """Finish the MCAP summary and write the final metadata.yaml. Idempotent.

        Never raises for a write failure, earlier or during the close itself: the file
        is closed in any case, and :attr:`error` says what failed."""
        with self._lock:
            if self._mcap is None:
                return
            mcap, self._mcap = self._mcap, None
            if self._params:
                self.custom_data[PARAMS_METADATA] = json.dumps(self._params, sort_keys=True, default=str)  # as recorded
            try:
                if self.error is None:
                    meta = self._metadata()
                    mcap.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(meta, sort_keys=False)})
                    mcap.finish()
            except OSError as e:
                self._fail(e, "finishing the summary")
            finally:
                try:
                    self._file.close()                    # closes the descriptor even when its last flush fails
                except OSError as e:
                    self._fail(e, "closing the file")
            if self.error is not None:
                self.custom_data["sea_control.write_error"] = self.error
            try:
                self._write_metadata_yaml(self._metadata())
            except OSError as e:
                self._fail(e, "writing metadata.yaml")

    # -- content ----------------------------------------------------------
    def add_topic(self, name: str, msgtype: str, qos: Optional[Mapping[str, Any]] = None,
                  serialization_format: str = "cdr") -> int:
        """Register a topic (a rosbag2 connection) and return its channel id."""
        with self._lock:
            self._require_open()
            if name in self._topics:
                t = self._topics[name]
                if t.msgtype != msgtype:
                    raise BagError(f"topic {name} already registered as {t.msgtype}, not {msgtype}")
                return t.channel_id
            text, digest = _msgdef(msgtype)
            if msgtype not in self._schemas:
                self._schemas[msgtype] = self._mcap.register_schema(msgtype, "ros2msg", text.encode())
            q = [qos_v9(qos or {})]
            cid = self._mcap.register_channel(name, serialization_format, self._schemas[msgtype],
                                              {"offered_qos_profiles": yaml.safe_dump(q, sort_keys=False).strip()})
            self._topics[name] = self._by_cid[cid] = _Topic(name, msgtype, q[0], cid, digest)
            return cid

    def write(self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: Optional[int] = None,
              sequence: int = 0) -> None:
        """Append one serialised message (stored byte for byte).

        Raises BagError once a write has failed (:attr:`error`); the message is counted in :attr:`lost`."""
        with self._lock:
            self._require_open()
            if self.error is not None:
                self.lost += 1
                raise BagError(self.error)
            try:
                self._mcap.add_message(channel_id, log_time_ns, bytes(data),
                                       publish_time_ns if publish_time_ns is not None else log_time_ns,
                                       sequence=int(sequence) & 0xFFFFFFFF)
            except OSError as e:                          # a full chunk is written out here
                self._fail(e, "writing a chunk")
                self.lost += 1
                raise BagError(self.error) from None
            self._by_id(channel_id).count += 1
            if self._t_first is None:
                self._t_first = log_time_ns
            self._t_last = max(self._t_last, log_time_ns)
        self.maybe_flush()

    def record_parameters(self, node: str, params: Mapping[str, Any]) -> None:
        """Record the parameters in effect of ``node`` (merged into earlier records) and flush."""
        with self._lock:
            self._require_open()
            self._params.setdefault(node, {}).update(params)
            if self.error is not None:                    # still in metadata.yaml at close
                return
            try:
                self._mcap.add_metadata(PARAMS_METADATA, {node: json.dumps(dict(params), sort_keys=True, default=str)})
            except OSError as e:
                self._fail(e, "writing the parameters")
                return
        self.flush()

    def maybe_flush(self) -> None:
        """Flush if the last flush is older than ``flush_period_s``."""
        if time.monotonic() - self._last_flush >= self.flush_period_s:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk, push it to the OS and refresh metadata.yaml's counts.

        A failure does not raise (timers call this): it sets :attr:`error`, and nothing is flushed after it."""
        with self._lock:
            self._last_flush = time.monotonic()
            if self._mcap is None or self.error is not None:
                return
            try:
                self._mcap.flush()
                if self._last_flush - self._last_meta >= self.metadata_period_s:
                    self._write_metadata_yaml()
            except OSError as e:
                self._fail(e, "flushing")

    def failure(self) -> Optional[str]:
        """None while every write succeeded; else one line: the first failure (:attr:`error`), then the
        messages written before it and lost after it (what a recorder or ``sea_run`` reports)."""
        if self.error is None:
            return None
        n = sum(t.count for t in self._topics.values())
        return f"{self.error}; {n} messages were written before, {self.lost} lost after"

    # -- helpers ----------------------------------------------------------
    def _fail(self, e: OSError, what: str) -> None:
        """Enter the failed state: keep the first reason (what failed, where, what the bag still holds)."""
        if self.error is None:
            self.error = (f"{what} failed for bag {self.path}: {e.strerror or e} (errno {e.errno}): recording stopped; "
                          f"the file keeps every chunk flushed before (about {self.flush_period_s:g} s of the newest "
                          "data is lost), readable without its summary")

    def _require_open(self) -> None:
        if self._mcap is None:
            raise BagError(f"bag {self.path} is not open: call open() first (or it was closed)")

    def _by_id(self, cid: int) -> _Topic:
        t = self._by_cid.get(cid)
        if t is not None:
            return t
        raise BagError(f"channel id {cid} is not registered in bag {self.path}")

    def _metadata(self) -> Dict[str, Any]:
        start = self._t_first or 0
        dur = max(0, self._t_last - start)
        n = sum(t.count for t in self._topics.values())
        return {
            "version": 9, "storage_identifier": "mcap",
            "duration": {"nanoseconds": dur}, "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": n,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.msgtype, "serialization_format": "cdr",
                                    "offered_qos_profiles": [t.qos], "type_description_hash": t.digest},
                 "message_count": t.count} for t in self._topics.values()],
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": [self.mcap_path.name],
            "files": [{"path": self.mcap_path.name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": dur}, "message_count": n}],
            "custom_data": dict(self.custom_data) or None, "ros_distro": "jazzy",
        }

    def _write_metadata_yaml(self, meta: Optional[Dict[str, Any]] = None) -> None:
        self._last_meta = time.monotonic()
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(yaml.dump({"rosbag2_bagfile_information": meta or self._metadata()}, Dumper=_Dumper,
                                 sort_keys=False))
        os.replace(tmp, self.path / "metadata.yaml")
