"""Broken files for the bad-input tests, made by hand so that each is broken in one known way."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path


def corrupt_png(path: Path) -> Path:
    """A PNG whose header is whole and whose image data is not zlib data: libpng fails in the
    read with "IDAT: incorrect header check" (and prints that line itself)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    header = struct.pack(">IIBBBBB", 32, 32, 8, 2, 0, 0, 0)  # 32 x 32, 8-bit RGB
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", b"not zlib data")
        + chunk(b"IEND", b"")
    )
    return path


def image_pair(folder: Path, *, seed: int = 3) -> tuple[Path, Path]:
    """``a.exr`` (24 x 32 RGB, seeded uniform values in [0.1, 1)) and ``b.exr`` (``a`` x 1.2)."""
    import numpy as np

    from metric_core import write_exr

    a = np.random.default_rng(seed).uniform(0.1, 1.0, (24, 32, 3)).astype(np.float32)
    write_exr(folder / "a.exr", a)
    write_exr(folder / "b.exr", a * 1.2)
    return folder / "a.exr", folder / "b.exr"
