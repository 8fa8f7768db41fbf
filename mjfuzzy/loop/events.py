"""A run's events: what happened at which step, a repeat on consecutive steps counted in
one entry."""

from __future__ import annotations

__all__ = ["record_event"]


def record_event(events: list, k: int, kind: str, detail) -> None:
    """Append an event; a repeat of the previous step's event extends it (``count``)."""
    last = events[-1] if events else None
    if last is not None and last["kind"] == kind and last["detail"] == detail \
            and last["last_k"] == k - 1:
        last["last_k"] = k
        last["count"] += 1
    else:
        events.append({"k": k, "last_k": k, "count": 1, "kind": kind, "detail": detail})
