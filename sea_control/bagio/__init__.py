"""rosbag2-compatible MCAP bags: a crash-tolerant writer and a streaming, recovering reader.

No rclpy import: the writer takes already-serialised CDR bytes (as an rclpy
``raw=True`` subscription delivers them) and stores them as they are, so
recording never re-serialises. The bag is a rosbag2 directory::

    BAG/metadata.yaml      rosbag2 metadata, version 9, storage_identifier mcap
    BAG/BAG.mcap           profile "ros2", schemas "ros2msg", channel metadata
                           "offered_qos_profiles" (YAML, v9 layout)

and is read by ``ros2 bag``, rosbags and the mcap tools alike.

Crash tolerance
---------------
Chunks are small (``chunk_size``, default 64 KiB) and :meth:`BagWriter.maybe_flush`
closes the open chunk and flushes the file every ``flush_period_s`` (default
0.025 s). A SIGKILL therefore loses the last flush period plus whatever the
process had received but not yet written (a scheduling backlog under load):
measured in ``test/test_recorder.py``. ``metadata.yaml`` is written at
open and rewritten every ``metadata_period_s`` (2 s) with the counts so far, so a killed bag is
still a recognisable rosbag2 directory; :class:`BagReader` ignores its stale
counts and recovers every complete chunk of the MCAP file.

Damage
------
A damaged record is named by its place: its kind and byte offset (in the file, or in a chunk's
decompressed records and the chunk's offset), what its decoder said and what was expected. One
before any message makes the file unreadable (BagError); a damaged chunk later is skipped (its
byte offset and the log times of its messages in ``recovery.reason``), a damaged frame ends the
read there. A message whose bytes a caller cannot decode is named by :meth:`BagReader.where`
(message number in the file and on its topic, log time, byte offset of its CDR bytes; a second
pass, made only then) and :meth:`BagReader.message_error`, as ``sea_analyze`` and ``sea_replay`` do.

Parameters
----------
Recorded parameters are MCAP *metadata* records named
``sea_control.parameters`` whose entries map a node name to a JSON object
``{param: value}``; later records update earlier ones. Runtime changes travel
on the ``/parameter_events`` topic (rcl_interfaces/msg/ParameterEvent), which
the recorder records like any other topic. At close the merged parameters are
also written to ``metadata.yaml`` ``custom_data["sea_control.parameters"]``.

Message records carry ``log_time`` = receive time and ``publish_time`` =
source time (ns, wall clock), and ``sequence`` = the publisher's DDS
publication sequence number (0 when unknown), from which drops are counted.

Examples
--------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp()) / "bag"
>>> w = BagWriter(d).open()
>>> cid = w.add_topic("/x", "std_msgs/msg/Float64", {"reliability": "reliable", "depth": 100})
>>> w.write(cid, b"\\x00\\x01\\x00\\x00" + bytes(8), 1000, sequence=1)
>>> w.close()
>>> r = BagReader(d)
>>> r.topics["/x"].msgtype, r.topics["/x"].count, r.recovery.complete
('std_msgs/msg/Float64', 1, True)
"""
from __future__ import annotations

from sea_control.bagio.common import PARAMS_METADATA, BagError
from sea_control.bagio.reader import BagMessage, BagReader, MessagePosition, Recovery, TopicInfo, find_mcap
from sea_control.bagio.writer import BagWriter, qos_v9

__all__ = ["PARAMS_METADATA", "BagError", "BagMessage", "BagReader", "BagWriter", "MessagePosition", "Recovery", "TopicInfo",
           "find_mcap", "qos_v9"]
