"""The extent of a bag's recording, on its receive-time clock: messages with outlier times left out.

The mapped topics' messages, in time order, fall into stretches separated by more than `gap_ns` in
which no message arrives. A stretch of fewer than `min_stretch` messages (a clock glitch: a time in
2100, at 0 or 1 ns, a day before or after the rest) is not part of the recording when the bag has a
longer stretch: its messages are dropped, each reported with its topic and time. The converter's
frame grid then never reaches an outlier, and a gap between two real stretches ends the
autonomous run before it (`bag.py`). Both limits are the robot profile's (`gap_s`,
`min_stretch_messages`).
"""

from __future__ import annotations

from datetime import datetime, timezone
from typing import Callable, Iterable, Iterator, TypeVar

Message = TypeVar("Message", bound=tuple)  # (connection, time_ns, ...), as AnyReader yields


def recorded_messages(messages: Iterable[Message], drop: Callable[[Message], None], gap_ns: int,
                      min_stretch: int) -> Iterator[Message]:
    """`messages` (time-ordered, the time at index 1) without those of stretches shorter than
    `min_stretch`, each passed to `drop`; a bag with no stretch that long keeps them all."""
    held: list[Message] = []  # short stretches, until a long one shows they are outliers
    stretch: list[Message] = []  # the current stretch, while it is short
    recorded = long_stretch = False
    last_ns = None
    for message in messages:
        if last_ns is not None and message[1] - last_ns > gap_ns:
            held.extend([] if long_stretch else stretch)
            stretch, long_stretch = [], False
            if recorded:
                _drop_all(held, drop)
        last_ns = message[1]
        if long_stretch:
            yield message
            continue
        stretch.append(message)
        if len(stretch) >= min_stretch:
            _drop_all(held, drop)
            yield from stretch
            stretch, recorded, long_stretch = [], True, True
    held.extend([] if long_stretch else stretch)
    if recorded:
        _drop_all(held, drop)
    yield from held  # left only when no stretch was long: then nothing is an outlier


def _drop_all(messages: list, drop: Callable) -> None:
    for message in messages:
        drop(message)
    messages.clear()


def clock_text(time_ns: int) -> str:
    """`t=NS ns (YYYY-MM-DD HH:MM:SS UTC)`: a bag time with its date, outliers included."""
    try:
        moment = datetime.fromtimestamp(time_ns / 1e9, tz=timezone.utc)
        return f"t={time_ns} ns ({moment:%Y-%m-%d %H:%M:%S} UTC)"
    except (OverflowError, OSError, ValueError):
        return f"t={time_ns} ns"
