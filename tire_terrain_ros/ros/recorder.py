"""The node's recording: one bag at a time of every topic it subscribes and publishes, and
closing it on SIGINT and SIGTERM whatever the process is doing.

The bag package writes; this module decides what goes into a recording, where it goes,
and when it must end (a write that fails stops the recording and is reported once).
"""
from __future__ import annotations

import signal
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from types import FrameType
from typing import Union

from rclpy.qos import QoSProfile

from ..bag import BagWriter, RecordingError

__all__ = ["Recorder", "default_bag_path", "install_signal_handlers"]

#: What ``signal.getsignal`` gives: a handler, ``SIG_DFL`` / ``SIG_IGN``, or None (installed outside Python).
_SignalHandler = Union[Callable[[int, Union[FrameType, None]], object], int, signal.Handlers, None]


def default_bag_path() -> Path:
    """``runs/<local time>``, with a counter if that folder exists."""
    base = Path("runs") / time.strftime("%Y_%m_%d-%H_%M_%S")
    target, n = base, 1
    while target.exists():
        n += 1
        target = base.with_name(f"{base.name}_{n}")
    return target


class Recorder:
    """Records raw CDR messages of a fixed set of topics into one bag at a time.

    Args:
        topics: topic name to (ROS type name, offered QoS) of everything a recording holds.
        node_name: stored in the bag's ``custom_data``.
        on_failure: called with the reason when a write fails and the recording stops.
    """

    def __init__(self, topics: dict[str, tuple[str, QoSProfile]], node_name: str,
                 on_failure: Callable[[str], None]) -> None:
        self.topics, self.node_name, self.on_failure = topics, node_name, on_failure
        self.writer: BagWriter | None = None
        self.last = ""  # what the last recording holds, once closed

    @property
    def active(self) -> bool:
        return self.writer is not None

    def start(self, path: str, custom_data: dict[str, str] | None = None) -> Path:
        """Start recording to ``path`` ('' = :func:`default_bag_path`), with ``custom_data`` in its metadata.

        Raises:
            RecordingError: the bag cannot be created (it exists, or the path is unusable).
        """
        if self.writer is not None:
            raise RecordingError(f"already recording to {self.writer.path}")
        try:
            target = Path(path) if path else default_bag_path()
            writer = BagWriter(target, custom_data={"node": self.node_name, **(custom_data or {})})
        except (OSError, ValueError) as exc:  # a path the OS refuses (too long, not a name)
            raise RecordingError(f"cannot record to {path!r}: {exc}") from None
        try:
            for topic, (type_name, qos) in self.topics.items():
                writer.add_topic(topic, type_name, qos)
        except RecordingError:
            writer.close()
            raise
        self.writer = writer
        return target

    def stop(self) -> str:
        """Close the recording, if any; returns what it holds ('' when none was open).

        Raises:
            RecordingError: the bag cannot be finished (it is closed as far as possible).
        """
        writer, self.writer = self.writer, None
        if writer is None:
            return ""
        try:
            writer.close()
        finally:
            self.last = f"recorded {writer.message_count} messages to {writer.path}"
        return self.last

    def write_raw(self, topic: str, data: bytes, t_ns: int) -> None:
        """Append CDR bytes; a failing write stops the recording and reports it."""
        writer = self.writer
        if writer is None:
            return
        try:
            writer.write_raw(topic, data, max(t_ns, 0))
        except RecordingError as exc:
            self._failed(exc)

    def write(self, topic: str, msg: object, t_ns: int) -> None:
        """Append a message object (serialized by the bag package)."""
        writer = self.writer
        if writer is None:
            return
        try:
            writer.write(topic, msg, max(t_ns, 0))
        except RecordingError as exc:
            self._failed(exc)

    def _failed(self, exc: RecordingError) -> None:
        try:
            self.stop()
        except RecordingError:
            pass  # the bag was already failing; the first reason is the one to report
        self.on_failure(f"recording stopped: {exc}")


def install_signal_handlers(
    writer: BagWriter, signals: Iterable[int] = (signal.SIGINT, signal.SIGTERM),
) -> Callable[[], None]:
    """Close ``writer`` when the process receives one of ``signals``, then chain on.

    After closing, each handler passes the signal to the handler it replaced; where that
    was the default, SIGINT raises ``KeyboardInterrupt`` and other signals raise
    ``SystemExit(128 + signum)``, so ``finally`` blocks still run. A signal the process
    ignores stays ignored. A signal that interrupts the writer mid-write is handled once
    that write is complete. Several writers can be guarded by calling this once per
    writer. Call it from the main thread, before ``rclpy.init()``, so that rclpy's own
    handler forwards to these.

    Returns:
        A function that restores the replaced handlers (where still installed).
    """
    previous: dict[int, _SignalHandler] = {}
    for signum in signals:
        handler = signal.getsignal(signum)
        if handler is not signal.SIG_IGN:
            previous[signal.Signals(signum)] = handler
    active = True

    def on_signal(signum: int, frame: FrameType | None) -> None:
        if writer.defer_if_writing(lambda: on_signal(signum, frame)):
            return  # interrupted inside the writer: that call finishes first
        if active:
            writer.close()
        chained = previous.get(signum)
        if callable(chained):
            chained(signum, frame)
        elif signum == signal.SIGINT:
            raise KeyboardInterrupt
        else:
            raise SystemExit(128 + signum)

    for signum in previous:
        signal.signal(signum, on_signal)

    def restore() -> None:
        nonlocal active
        active = False
        for signum, handler in previous.items():
            if signal.getsignal(signum) is on_signal:
                signal.signal(signum, signal.SIG_DFL if handler is None else handler)

    return restore
