"""Seeds, random streams, lane buffers and film-size limits for Mitsuba kernel launches.

Plain numpy, no Mitsuba.

What :mod:`progressive.mitsuba.renderer` needs to launch kernels that compile once and draw
independent numbers: 32-bit sampler seeds from any Python int and a stream tag (splitmix64,
[Steele2014]), the power-of-two split that keeps native passes
bit-reproducible, and aligned host buffers.

References
----------
[Steele2014] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import os

import numpy as np

__all__ = [
    "MAX_FILM_PIXELS",
    "MIN_LANES",
    "STREAM_PIXELS",
    "STREAM_REPLACED",
    "STREAM_SPLAT",
    "STREAM_SUBPASS",
    "STREAM_UNALIGNED",
    "aligned",
    "as_float",
    "check_film_size",
    "native_blocks_keep_pixels",
    "powers_of_two",
    "seed_u32",
]

# Stream tags that keep the random numbers of render_pixels apart from those of render_pass:
# with equal seeds and layouts they would otherwise draw identical samples.
STREAM_PIXELS = 0x5EED_0001
# Full-frame passes of a replaced (non-independent) sampler, and the power-of-two sub-passes of
# a native pass after the first.
STREAM_REPLACED = 0x5EED_0002
STREAM_SUBPASS = 0x5EED_0003
# Full-frame passes of the scene's own sampler through a non-box filter
# (:mod:`progressive.mitsuba.splat`). Far from the tags above: sub-passes add their index to
# STREAM_SUBPASS.
STREAM_SPLAT = 0x5EED_5000

# Per-pixel passes standing in for a native box-filter call whose work blocks would cut a
# pixel's samples (native_blocks_keep_pixels).
STREAM_UNALIGNED = 0x5EED_6000

#: Fewest lanes of a kernel launch: Dr.Jit compiles different kernels for wavefronts of 1 and 2
#: lanes (measured on 3.9.1), so smaller launches are padded with masked-off lanes.
MIN_LANES = 4


def seed_u32(seed: int, stream: int = 0) -> int:
    """A 32-bit sampler seed for a Python int seed and a stream tag.

    Mitsuba takes 32-bit seeds. Seeds already in range and stream 0 pass unchanged (so a pass
    matches ``integrator.render(seed=seed)``); anything else is hashed (splitmix64) so that large
    or negative seeds, and different streams, do not collide systematically.
    """
    seed = int(seed)
    if stream == 0 and 0 <= seed < 2**32:
        return seed
    z = seed * 0x9E3779B97F4A7C15 + stream * 0xD1B54A32D192ED03 + 0x632BE59BD9B4E019
    z &= 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    z ^= z >> 31
    return (z ^ (z >> 32)) & 0xFFFFFFFF


def powers_of_two(n: int) -> list[int]:
    """The powers of two that sum to ``n`` (its binary digits), largest first: 37 -> [32, 4, 1]."""
    return [1 << b for b in range(n.bit_length() - 1, -1, -1) if n >> b & 1]


def native_blocks_keep_pixels(n_pixels: int, spp: int, workers: int) -> bool:
    """Whether a native Mitsuba call of ``spp`` (a power of two) keeps each pixel in one block.

    Mitsuba's render gives pixel ``p`` the lanes ``[p * spp, (p + 1) * spp)``. Dr.Jit's LLVM
    launch (drjit-core ``LLVMThreadState::launch``) cuts ``size`` lanes into one block per SIMD
    packet (4 to 16 lanes) when there are no more packets than ``workers``; into ``2 * workers``
    (older releases: ``workers``) blocks of ``ceil(packets / blocks)`` packets up to
    ``2 * 16384 * workers`` lanes; else into blocks of 16384 lanes. A block that is not a
    multiple of ``spp`` splits some pixel's samples between two blocks, and with them the order
    of its float32 adds (measured: a 33 x 33 frame at 32 spp differs between runs). Safe: up to
    4 samples (a multiple of every packet), the 16384-lane regime, or a pixel count that is a
    multiple of ``2 * workers`` (then every block size above is a multiple of ``spp``).
    """
    if spp <= 4 or workers <= 1:
        return True
    if n_pixels * spp > 2 * 16384 * workers:
        return spp <= 16384
    return n_pixels % (2 * workers) == 0


def as_float(value) -> float:
    """A Python float from a Mitsuba scalar or size-1 JIT array."""
    try:
        return float(value)
    except TypeError:
        return float(np.asarray(value).ravel()[0])


def aligned(array: np.ndarray, alignment: int = 64) -> np.ndarray:
    """A copy of a 1-D array whose buffer starts on an ``alignment``-byte boundary.

    Dr.Jit uses numpy buffers in place and emits aligned or unaligned loads depending on the
    address, which changes the kernel's hash: with a random address a kernel can compile twice.
    """
    itemsize = array.dtype.itemsize
    raw = np.empty(array.size + alignment // itemsize, dtype=array.dtype)
    skip = (-raw.ctypes.data % alignment) // itemsize
    out = raw[skip : skip + array.size]
    out[...] = array
    return out


#: Largest film a pass can hold: Dr.Jit sizes a wavefront with 32 bits, and a pass of one
#: sample per pixel is W x H lanes of several channels.
MAX_FILM_PIXELS = 1 << 26

#: Bytes per pixel the loop keeps (float64 sums, developed frames, prepared transforms).
_BYTES_PER_PIXEL = 200


def _physical_memory_bytes() -> int | None:
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):  # not POSIX
        return None


def check_film_size(width: int, height: int) -> None:
    """Refuse a film no pass can render (empty, too many pixels, or more than memory holds)."""
    if width < 1 or height < 1:
        raise ValueError(
            f"the film is {width} x {height} pixels: width and height must be at "
            "least 1 (check the scene's film and its -D values)"
        )
    pixels = width * height
    if pixels > MAX_FILM_PIXELS:
        raise ValueError(
            f"the film is {width} x {height} = {pixels:,} pixels, more than the "
            f"{MAX_FILM_PIXELS:,} a pass can hold: lower width or height"
        )
    memory = _physical_memory_bytes()
    if memory is not None and pixels * _BYTES_PER_PIXEL > memory // 2:
        raise ValueError(
            f"the film is {width} x {height} pixels: its sums and frames need about "
            f"{pixels * _BYTES_PER_PIXEL / 2**30:.0f} GiB, more than half this "
            f"machine's {memory / 2**30:.0f} GiB: lower width or height"
        )
