"""Watch a render converge: every pass's frame, and its estimated error per region, in tev.

A :class:`LiveView` owns one background thread and a slot that holds the newest frame only: the
render's thread copies the frame into the slot (the only cost it pays) and goes on; the
background thread, at the lowest OS priority where the system allows, computes the region map
(when the newest frame is the one it sends: a frame that a newer one replaced costs nothing) and
sends both. A viewer that is not running, refuses, or goes away mid-render costs one
:class:`~progressive.errors.LiveViewWarning`, raised on the render's thread at its next frame;
the render goes on unchanged, and the view connects again, at most every
:data:`RETRY_S`, so a tev started (or restarted) later picks the render up.

In tev the render is one image, named after the output: its ``R``, ``G``, ``B`` channels are the
frame (linear, the render's own units), and one more channel group, ``estimate.<unit>``, is the
remaining error the stop estimated for each region (``tile_px`` square, in the stop's unit, 0
until two passes can be compared).
"""

from __future__ import annotations

import os
import threading
import time
import warnings
from collections.abc import Callable

import numpy as np

from ..errors import LiveViewWarning, one_line
from ._tev import TevConnection, parse_address

#: Seconds between attempts to reach a viewer that was not there (or went away).
RETRY_S = 2.0

#: Seconds :meth:`LiveView.close` waits for the view's thread to finish the frame it holds.
FLUSH_S = 2.0


def _lower_priority() -> None:
    # Linux threads are scheduled on their own: a thread id given to setpriority renices that
    # thread only, so the render's threads keep their share of the CPU. Elsewhere: no-op.
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
    except (AttributeError, OSError):
        pass


def _blocks(regions: np.ndarray, tile_px: int, height: int, width: int) -> np.ndarray:
    """A map of one value per ``tile_px`` square region, as pixels (H x W float32)."""
    r = np.asarray(regions, dtype=np.float32)
    return np.repeat(np.repeat(r, tile_px, axis=0), tile_px, axis=1)[:height, :width]


def colour_channel_names(channels: int) -> tuple[str, ...]:
    """tev's channel names for a frame of ``channels`` channels: Y, or R, G, B (and beyond)."""
    if channels == 1:
        return ("Y",)
    return ("R", "G", "B", "A")[:channels] + tuple(f"C{i}" for i in range(4, channels))


class LiveView:
    """Sends a render's frames to tev from a background thread (see the module docstring).

    Parameters
    ----------
    address : str
        ``HOST:PORT`` of the running tev (:func:`progressive.live.parse_address`).
    name : str
        The image's name in tev (the output file's path, for ``progressive render``).
    width, height, channels : int
        The frame's size in pixels and its channel count.
    map_name : str
        The region map's channel (``estimate.visibility``, ...).
    tile_px : int
        Side of one region, pixels.
    connection : callable, optional
        ``(host, port) -> TevConnection``-like object; the default connects with time-outs.
    """

    def __init__(
        self,
        address: str,
        name: str,
        *,
        width: int,
        height: int,
        channels: int,
        map_name: str,
        tile_px: int,
        connection: Callable[[str, int], TevConnection] = TevConnection,
    ):
        host, port = parse_address(address)
        self.name = str(name)
        self.width, self.height = int(width), int(height)
        self.tile_px = int(tile_px)
        self.colour_channels = colour_channel_names(int(channels))
        self.map_channel = str(map_name)
        self._connection = connection(host, port)
        self.address = self._connection.address
        self._cond = threading.Condition()
        self._slot = None  # (frame, regions): the newest frame not yet taken
        self._closing = False
        self._stopped = False  # a bug stopped the view for good
        self._failure: str | None = None  # the first thing that went wrong: the warning
        self._reached = False  # a connection was made once
        self._created = False  # the image exists in the viewer connected to
        self._warned = False
        self._next_try = 0.0
        #: Frames sent whole, and frames replaced by a newer one before they could be sent.
        self.sent = 0
        self.dropped = 0
        self._thread = threading.Thread(
            target=self._run, name=f"tev live view {self.name}", daemon=True
        )
        self._thread.start()

    # -- the render's side ----------------------------------------------------------------

    def show(self, frame: np.ndarray, regions=None) -> None:
        """Queue ``frame`` (copied) and its region estimates for the viewer; returns at once.

        ``regions`` is an array of one value per region, a callable returning one (called on the
        background thread, and only if this frame is sent), or None (none yet).
        """
        self._warn_once()
        copy = np.array(frame, dtype=np.float32, copy=True)
        with self._cond:
            if self._closing:
                return
            if self._slot is not None:
                self.dropped += 1
            self._slot = (copy, regions)
            self._cond.notify()

    def close(self, *, flush_s: float = FLUSH_S) -> None:
        """Send the last frame, then stop; idempotent. tev keeps the image.

        The background thread finishes the frame it holds (waited for at most ``flush_s``);
        the newest frame, if it had not taken it, is then sent from the calling thread: the
        render is over, so nothing waits on it but this call (each send has its time-out).
        ``flush_s=0`` drops what was not sent yet.
        """
        with self._cond:
            last, self._slot = self._slot, None
            self._closing = True
            self._cond.notify_all()
        self._thread.join(timeout=max(flush_s, 0.0))
        if not self._thread.is_alive():  # else a send is stuck: the daemon keeps its socket
            if last is not None and flush_s > 0 and not self._stopped:
                self._deliver(*last)
            self._connection.close()
        self._warn_once()

    def _warn_once(self) -> None:
        if self._failure is not None and not self._warned:
            self._warned = True
            warnings.warn(self._failure, LiveViewWarning, stacklevel=3)

    # -- the background thread -------------------------------------------------------------

    def _run(self) -> None:
        _lower_priority()
        while True:
            with self._cond:
                while self._slot is None and not self._closing:
                    self._cond.wait()
                if self._closing:
                    return
                frame, regions = self._slot
                self._slot = None
            self._deliver(frame, regions)
            if self._stopped:
                return

    def _deliver(self, frame: np.ndarray, regions) -> None:
        """Connect (when a retry is due) and create the image if needed, then send the frame.
        Called by one thread at a time: the view's, or :meth:`close`'s after the view's ended."""
        try:
            if not self._connection.connected:
                self._created = False
                if time.monotonic() < self._next_try:
                    return  # the viewer was not there a moment ago: this frame is dropped
                self._next_try = time.monotonic() + RETRY_S
                self._connection.connect()
                self._reached = True
            if not self._created:
                self._connection.create_image(
                    self.name,
                    width=self.width,
                    height=self.height,
                    channels=self.colour_channels + (self.map_channel,),
                )
                self._created = True
            self._send(frame, regions)
            self.sent += 1
        except OSError as exc:
            self._lost(exc)
        except Exception as exc:  # a bug: stop the view, never the render
            self._lost(exc)
            self._stopped = True

    def _send(self, frame: np.ndarray, regions) -> None:
        self._connection.update_image(self.name, frame, self.colour_channels)
        if callable(regions):
            regions = regions()
        if regions is not None:
            self._connection.update_image(
                self.name,
                _blocks(regions, self.tile_px, self.height, self.width),
                (self.map_channel,),
            )

    def _lost(self, exc: Exception) -> None:
        self._connection.close()
        if self._failure is not None:
            return
        why = ((exc.strerror or str(exc)) if isinstance(exc, OSError) else "") or one_line(exc)
        if not isinstance(exc, OSError):
            self._failure = f"live view stopped: {why}; the render goes on without it"
        elif self._reached:
            frames = f"{self.sent} frame" + ("" if self.sent == 1 else "s")
            self._failure = (
                f"live view: tev at {self.address} went away after {frames} "
                f"({why}); the render goes on, and shows there again if tev comes "
                "back"
            )
        else:
            self._failure = (
                f"live view: no tev at {self.address} ({why}); the render goes on, "
                "and shows there once tev runs"
            )
