"""A stand-in for the tev viewer: a real TCP server that decodes tev's protocol, for the tests.

tev is not installable here, so the tests listen where it would and decode every packet as tev
does (the packet layout of tev's ``include/tev/Ipc.h`` and ``src/Ipc.cpp``: a little-endian uint32
length that counts itself, a one-byte type, then the fields; strings end in a zero byte, booleans
are one byte, integers little-endian). Written from that description, independently of the
client under test (``tevclient.packet``): a packet it cannot decode is recorded in ``errors``.

The server keeps what a viewer would show: each image's channels as H x W float32 arrays,
updated rectangle by rectangle.
"""

from __future__ import annotations

import socket
import struct
import threading
import time

import numpy as np

CREATE_IMAGE = 4
UPDATE_IMAGE_V3 = 6
CLOSE_IMAGE = 2


class _Reader:
    """The fields of one packet's payload, read in order (tev's IStream)."""

    def __init__(self, data: bytes):
        self.data, self.i = data, 0

    def take(self, n: int) -> bytes:
        if self.i + n > len(self.data):
            raise ValueError(f"packet ends at byte {len(self.data)}, field wants {self.i + n}")
        out = self.data[self.i : self.i + n]
        self.i += n
        return out

    def byte(self) -> int:
        return self.take(1)[0]

    def boolean(self) -> bool:
        value = self.byte()
        if value not in (0, 1):
            raise ValueError(f"a bool byte is {value}")
        return value == 1

    def int32(self) -> int:
        return struct.unpack("<i", self.take(4))[0]

    def int64(self) -> int:
        return struct.unpack("<q", self.take(8))[0]

    def string(self) -> str:
        end = self.data.index(b"\0", self.i)
        text = self.data[self.i : end].decode("utf-8")
        self.i = end + 1
        return text


def decode(packet: bytes) -> dict:
    """One whole packet (its length field included) as a dict; raises ValueError if malformed."""
    length = struct.unpack("<I", packet[:4])[0]
    if length != len(packet):
        raise ValueError(f"length field {length} for a packet of {len(packet)} bytes")
    r = _Reader(packet)
    r.take(4)
    kind = r.byte()
    if kind == CREATE_IMAGE:
        out = {
            "type": "create",
            "grab_focus": r.boolean(),
            "name": r.string(),
            "width": r.int32(),
            "height": r.int32(),
        }
        n = r.int32()
        out["channels"] = [r.string() for _ in range(n)]
    elif kind == UPDATE_IMAGE_V3:
        out = {"type": "update", "grab_focus": r.boolean(), "name": r.string()}
        n = r.int32()
        out["channels"] = [r.string() for _ in range(n)]
        out["x"], out["y"], out["width"], out["height"] = (r.int32() for _ in range(4))
        offsets = [r.int64() for _ in range(n)]
        strides = [r.int64() for _ in range(n)]
        pixels = out["width"] * out["height"]
        size = max(o + (pixels - 1) * s + 1 for o, s in zip(offsets, strides))
        data = np.frombuffer(r.take(4 * size), dtype="<f4")
        out["data"] = {
            name: data[o : o + (pixels - 1) * s + 1 : s].reshape(out["height"], out["width"])
            for name, o, s in zip(out["channels"], offsets, strides)
        }
    elif kind == CLOSE_IMAGE:
        out = {"type": "close", "name": r.string()}
    else:
        raise ValueError(f"unknown packet type {kind}")
    if r.i != len(packet):
        raise ValueError(f"{len(packet) - r.i} bytes left over in a {out['type']} packet")
    return out


class TevServer:
    """Listens on 127.0.0.1 (a free port unless given); decodes and applies what arrives.

    ``images[name]`` is ``{"width", "height", "channels": {channel: H x W array}}``; ``packets``
    every decoded packet (without pixel data); ``errors`` what could not be decoded.
    ``hang_up_after`` closes the connection (and the listening socket) after that many packets:
    a viewer that quits mid-render.
    """

    def __init__(self, port: int = 0, *, hang_up_after: int | None = None):
        self._listen = socket.create_server(("127.0.0.1", port))
        self.port = self._listen.getsockname()[1]
        self.address = f"127.0.0.1:{self.port}"
        self.hang_up_after = hang_up_after
        self.images: dict[str, dict] = {}
        self.packets: list[dict] = []
        self.errors: list[str] = []
        self.connections = 0
        self.hung_up = False
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._stop = False
        self._thread = threading.Thread(target=self._accept, daemon=True)
        self._thread.start()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    def _accept(self) -> None:
        self._listen.settimeout(0.05)
        while not self._stop:
            try:
                conn, _ = self._listen.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            with self._lock:
                self.connections += 1
            threading.Thread(target=self._serve, args=(conn,), daemon=True).start()

    def _serve(self, conn: socket.socket) -> None:
        buffer = b""
        with conn:
            conn.settimeout(0.05)
            while not self._stop:
                try:
                    chunk = conn.recv(1 << 20)
                except TimeoutError:
                    continue
                except OSError:
                    return
                if not chunk:
                    return
                buffer += chunk
                while len(buffer) >= 4:
                    length = struct.unpack("<I", buffer[:4])[0]
                    if length < 5:
                        self._error(f"packet length {length}")
                        return
                    if len(buffer) < length:
                        break
                    packet, buffer = buffer[:length], buffer[length:]
                    if not self._apply(packet):
                        return  # hung up

    def _error(self, message: str) -> None:
        with self._lock:
            self.errors.append(message)
            self._changed.notify_all()

    def _apply(self, packet: bytes) -> bool:
        try:
            p = decode(packet)
        except (ValueError, UnicodeDecodeError) as exc:
            self._error(str(exc))
            return True
        with self._lock:
            data = p.pop("data", None)
            self.packets.append(p)
            name = p.get("name")
            if p["type"] == "create":
                self.images[name] = {
                    "width": p["width"],
                    "height": p["height"],
                    "channels": {
                        c: np.zeros((p["height"], p["width"]), np.float32) for c in p["channels"]
                    },
                }
            elif p["type"] == "update":
                image = self.images.get(name)
                if image is None:
                    self.errors.append(f"update of image '{name}' before it was created")
                else:
                    for channel, values in data.items():
                        if channel not in image["channels"]:
                            self.errors.append(f"update of unknown channel '{channel}'")
                            continue
                        image["channels"][channel][
                            p["y"] : p["y"] + p["height"], p["x"] : p["x"] + p["width"]
                        ] = values
            self._changed.notify_all()
            if self.hang_up_after is not None and len(self.packets) >= self.hang_up_after:
                self.hung_up = True
                self._stop = True
                self._listen.close()
                return False
        return True

    def wait_for(self, condition, timeout_s: float = 10.0) -> bool:
        """Wait until ``condition(self)`` holds (checked under the lock); whether it did."""
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while not condition(self):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._changed.wait(left)
            return True

    def settle(
        self, name: str, channels, expected, *, rtol: float = 0.0, timeout_s: float = 10.0
    ) -> np.ndarray | None:
        """Wait until the named channels of an image hold ``expected`` (the last packets may
        still be on their way when the sender returns); the channels as they are then."""
        expected = np.asarray(expected, dtype=np.float32)

        def holds(server):
            image = server.images.get(name)
            if image is None or any(c not in image["channels"] for c in channels):
                return False
            got = np.stack([image["channels"][c] for c in channels], axis=-1)
            return got.shape == expected.shape and np.allclose(got, expected, rtol=rtol, atol=0)

        self.wait_for(holds, timeout_s)
        return self.image(name, channels) if name in self.images else None

    def image(self, name: str, channels) -> np.ndarray:
        """The named channels of an image as H x W x C float32."""
        with self._lock:
            return np.stack([self.images[name]["channels"][c] for c in channels], axis=-1)

    def stop(self) -> None:
        self._stop = True
        try:
            self._listen.close()
        except OSError:
            pass
        self._thread.join(timeout=2)


def free_port() -> int:
    """A TCP port nothing listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
