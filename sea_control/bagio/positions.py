"""Where a message is in its MCAP file, for error messages about it (:class:`PositionLookup`, a base of
:class:`~sea_control.bagio.reader.BagReader`): a second pass over the file, made only when an error is
reported, so that normal reading is not slower."""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict, List, NamedTuple, Optional, Sequence, Tuple

from sea_control.bagio.common import BagError

if TYPE_CHECKING:
    from sea_control.bagio.reader import BagMessage


class MessagePosition(NamedTuple):
    """Where a message is in its MCAP file (:meth:`BagReader.locate`): its number in file order among
    all messages and among its topic's (from 1), and the byte offset of its record: in the file, or,
    in a chunk, in the chunk's decompressed records (``chunk_at``: the chunk record's byte offset)."""

    number: int
    topic_number: int
    record_at: int
    chunk_at: Optional[int]

    @property
    def payload_at(self) -> int:
        """Byte offset of the serialised message (its first CDR byte) where :attr:`record_at` counts."""
        return self.record_at + 9 + 22   # opcode + length, then channel id, sequence, log and publish time


class PositionLookup:
    """:meth:`locate` / :meth:`where` of a message; needs the reader's ``_scan(topics, positions=True)``,
    ``mcap_path``, ``recovery`` and ``topics``."""

    mcap_path: Any
    recovery: Any
    topics: Dict[str, Any]

    def locate(self, m: BagMessage) -> Optional[MessagePosition]:
        """Where message ``m`` (its topic, log time and bytes, as :meth:`messages` yielded them) is in
        the file: a second pass, made only for an error message; None if it is not found again."""
        return self.locate_all([m])[0]

    def locate_all(self, ms: Sequence[BagMessage]) -> List[Optional[MessagePosition]]:
        """:meth:`locate` of each of ``ms``, in one pass over the file (stopping once all are found)."""
        out: List[Optional[MessagePosition]] = [None] * len(ms)
        want: Dict[Tuple[str, int], List[int]] = {}
        for i, m in enumerate(ms):
            want.setdefault((m.topic, m.log_time_ns), []).append(i)
        left = len(ms)
        if left:
            for cand, p in self._scan({m.topic for m in ms}, positions=True):
                for i in want.get((cand.topic, cand.log_time_ns), ()):
                    if out[i] is None and cand.data == ms[i].data:
                        out[i] = p
                        left -= 1
                if not left:
                    break
        return out

    def where(self, m: BagMessage) -> str:
        """``message 12 of 6000 in FILE (6 of 3000 on TOPIC), log time T ns, its N serialised bytes at byte B
        of the file`` (or ``of the decompressed chunk at byte C``): the place of ``m``, for an error about it."""
        return self.where_all([m])[0]

    def where_all(self, ms: Sequence[BagMessage]) -> List[str]:
        """:meth:`where` of each of ``ms``, with one pass over the file for all of them."""
        return [self._where_text(m, p) for m, p in zip(ms, self.locate_all(ms))]

    def _where_text(self, m: BagMessage, p: Optional[MessagePosition]) -> str:
        if p is None:
            return f"a message of log time {m.log_time_ns} ns in {self.mcap_path} (not found again in the file)"
        n_topic = self.topics[m.topic].count if m.topic in self.topics else "?"
        at = "of the file" if p.chunk_at is None else f"of the decompressed chunk at byte {p.chunk_at}"
        return (f"message {p.number} of {self.recovery.messages} in {self.mcap_path} ({p.topic_number} of {n_topic} on "
                f"{m.topic}), log time {m.log_time_ns} ns, its {len(m.data)} serialised bytes at byte {p.payload_at} {at}")

    def message_error(self, m: BagMessage, problem: str, expected: str) -> BagError:
        """``TOPIC: problem: expected ...; WHERE`` (:meth:`where`) as a BagError, to raise."""
        return BagError(f"{m.topic}: {problem}: expected {expected}; {self.where(m)}")
