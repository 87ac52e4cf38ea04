"""What a ``sea_analyze`` summary says about a bag cut short or a run stopped early.

One wording, as plain text, for the table :func:`sea_control.analysis.cli.render`
prints and the warnings of ``report.html`` (:func:`sea_control.analysis.report.write_report`,
which escapes it): the ``recovery`` facts (why the bag is truncated, messages
recovered, chunks read, bytes lost, damaged chunks skipped) and the ``coverage``
facts (samples recorded of those the run should have). The truncation wording is the bag
reader's own, so ``sea_replay``'s ``source_recovery`` says the same.
"""
from __future__ import annotations

from typing import Any, Mapping, Optional

from sea_control.bagio.reader import truncation_text


def truncated(rec: Mapping[str, Any]) -> Optional[str]:
    """``TRUNCATED: ...`` from a summary's ``recovery``; None for an intact bag file (the wording of
    :func:`sea_control.bagio.reader.truncation_text`, which ``sea_replay`` reports too)."""
    return truncation_text(rec)


def incomplete(cov: Mapping[str, Any], rec: Optional[Mapping[str, Any]] = None) -> Optional[str]:
    """``INCOMPLETE RUN: ...`` from a summary's ``coverage`` (and ``recovery``, which tells a damaged bag file
    from a lossy transport); None unless the bag is known to hold less than the run."""
    if cov.get("complete") is not False:
        return None
    rec = rec or {}
    if (cov.get("samples_spanned") or 0) < cov["samples_expected"]:
        why = "the run or the recorder stopped early"
    elif rec.get("chunks_damaged") or rec.get("messages_unknown_channel"):
        why = "the run reached its last sample; the others were lost with the damaged chunk(s) of the bag file: see missing (k)"
    else:
        why = ("the run reached its last sample; the others were lost in transport, as best-effort QoS in real time "
               "allows: see missing (k)")
    return f"INCOMPLETE RUN: {cov['samples_recorded']} of {cov['samples_expected']} samples recorded ({why})"
