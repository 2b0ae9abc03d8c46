"""A client of the tev viewer's TCP protocol: open a connection, create an image, update it.

tev [Muller2017] listens on ``127.0.0.1:14158`` unless started with ``--host``. Its protocol
(``src/Ipc.cpp`` and ``include/tev/Ipc.h`` of [Muller2017]) is a stream of packets, each a
little-endian ``uint32`` length that counts itself, a one-byte type, then the fields: ``CreateImage`` (4) makes an image of a name,
size and channel names, replacing one of the same name; ``UpdateImage`` (6, its third version)
writes a rectangle of some channels, given per channel as an offset and a stride into one float32
array. tev answers nothing.

The packets are built by ``tevclient.packet`` (the protocol's own Python client, by tev's author,
BSD 3-Clause from release 1.0.4 on; 1.0.0 to 1.0.3 were GPLv3, hence the lower bound). The socket
is our own: tevclient's has no time-outs, and a viewer that is not there, refuses, or stops reading
must never hold the render up (:mod:`progressive.live._view` also keeps all of this off the render's
thread).

References
----------
[Muller2017] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import re
import socket

import numpy as np

#: tev's own default (its ``--host`` flag's help: "Default is 127.0.0.1:14158").
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 14158
DEFAULT_ADDRESS = f"{DEFAULT_HOST}:{DEFAULT_PORT}"

#: Side of the rectangles an image is sent in: tevclient's own tiling (a 128 x 128 RGB tile is
#: 192 KiB, well inside tev's 1 MiB receive buffer, which grows for larger packets anyway).
TILE_PX = 128

#: Seconds a connect or a send may take before the viewer counts as gone.
TIMEOUT_S = 2.0

_HOST_NAME = re.compile(r"^[A-Za-z0-9]([A-Za-z0-9.-]*[A-Za-z0-9])?$")


def parse_address(text: str) -> tuple[str, int]:
    """``(host, port)`` of a tev address: ``HOST:PORT``, ``HOST`` (port 14158), ``:PORT``
    (host 127.0.0.1) or ``[IPv6]:PORT``. Syntax only: nothing is looked up.

    Raises ``ValueError`` naming the problem and the expected form.
    """
    if not isinstance(text, str):
        raise TypeError(f"tev address must be a string such as '{DEFAULT_ADDRESS}', got {text!r}")
    raw = text.strip()

    def bad(why: str) -> ValueError:
        return ValueError(f"tev address '{text}' {why}: give HOST:PORT, e.g. {DEFAULT_ADDRESS}")

    if not raw:
        raise bad("is empty")
    if raw.startswith("["):  # [IPv6]:PORT
        host, sep, rest = raw[1:].partition("]")
        if not sep or not host:
            raise bad("has an unclosed [IPv6] host")
        if rest and not rest.startswith(":"):
            raise bad("has text after the [IPv6] host")
        port_text = rest[1:] if rest else str(DEFAULT_PORT)
        try:
            socket.inet_pton(socket.AF_INET6, host)
        except OSError:
            raise bad(f"has '{host}' in brackets, which is no IPv6 address") from None
    else:
        host, sep, port_text = raw.rpartition(":")
        if not sep:
            host, port_text = raw, str(DEFAULT_PORT)
        elif not host:
            host = DEFAULT_HOST
        if ":" in host:
            raise bad("has more than one ':' (write an IPv6 host in brackets: [::1]:14158)")
        if not _HOST_NAME.match(host):
            raise bad(f"has no valid host name ('{host}')")
    if not port_text.isdigit():
        raise bad(f"has port '{port_text}', which is not a number")
    port = int(port_text)
    if not 1 <= port <= 65535:
        raise bad(f"has port {port}, outside 1-65535")
    return host, port


def _packet():
    import tevclient.packet  # only when a live view is asked for

    return tevclient.packet


class TevConnection:
    """One connection to a running tev, with time-outs on connecting and sending.

    Every method raises ``OSError`` (``ConnectionRefusedError``, ``BrokenPipeError``,
    ``TimeoutError``, ``socket.gaierror``, ...) when the viewer is not there or goes away.
    """

    def __init__(self, host: str, port: int, *, timeout_s: float = TIMEOUT_S):
        self.host, self.port, self.timeout_s = host, int(port), float(timeout_s)
        self._socket: socket.socket | None = None

    @property
    def address(self) -> str:
        return f"[{self.host}]:{self.port}" if ":" in self.host else f"{self.host}:{self.port}"

    def connect(self) -> None:
        self.close()
        self._socket = socket.create_connection((self.host, self.port), timeout=self.timeout_s)
        # Frames are sent whole, then nothing until the next pass: no reason to hold a tail back.
        self._socket.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    @property
    def connected(self) -> bool:
        return self._socket is not None

    def _send(self, data) -> None:
        if self._socket is None:
            raise ConnectionError("not connected to tev")
        self._socket.sendall(data)

    def create_image(self, name: str, *, width: int, height: int, channels, grab_focus=True):
        """A blank image of ``channels`` (names), replacing tev's image of the same name."""
        self._send(
            _packet().create_image(name, int(width), int(height), list(channels), bool(grab_focus))
        )

    def update_image(
        self, name: str, pixels: np.ndarray, channels, *, x: int = 0, y: int = 0
    ) -> None:
        """Write ``pixels`` (H x W x C, or H x W for one channel) into ``channels`` of ``name``,
        its top-left corner at (``x``, ``y``), in rectangles of :data:`TILE_PX`."""
        pixels = np.asarray(pixels, dtype=np.float32)
        if pixels.ndim == 2:
            pixels = pixels[..., None]
        if pixels.ndim != 3 or pixels.shape[2] != len(channels):
            raise ValueError(f"{len(channels)} channel names for pixels of shape {pixels.shape}")
        build = _packet().update_image
        h, w = pixels.shape[:2]
        for top in range(0, h, TILE_PX):
            for left in range(0, w, TILE_PX):
                tile = pixels[top : top + TILE_PX, left : left + TILE_PX]
                self._send(build(name, tile, list(channels), x + left, y + top, False))

    def close(self) -> None:
        if self._socket is not None:
            try:
                self._socket.close()
            finally:
                self._socket = None
