"""Where the benchmarks keep things: the results folder, the cache, and atomic writes of both.

``benchmarks/results/`` holds what RESULTS.md quotes (committed); ``benchmarks/cache/`` holds
renders and judgements that are costly to redo (git-ignored). Every write is atomic, so that an
interrupted run never leaves a half-written file for ``--reanalyse`` to trip on. Cache entries
are named by :func:`cache_key` of a text that identifies what was computed (the scene dict's
text, the Mitsuba version, spp and seed): a changed input computes anew.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from metric_core.io import atomic_write

from .errors import BadInput

ROOT = Path(__file__).resolve().parents[2]
RESULTS_DIR = ROOT / "benchmarks" / "results"
CACHE_DIR = ROOT / "benchmarks" / "cache"


def write_text(path, text: str) -> Path:
    """``text`` to ``path`` atomically (the folder made if missing)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def write_json(path, obj, *, indent: int | None = 1, strict: bool = False, **dumps) -> Path:
    """``obj`` as JSON (and a newline) to ``path`` atomically.

    ``strict``: NaN and infinities written as ``null``, numpy values as plain numbers
    (:func:`progressive.outputs.strict_json`, the renders' own JSON rule). ``dumps`` goes to
    :func:`json.dumps` (``default=float`` for numpy scalars in a non-strict file).
    """
    if strict:
        from progressive.outputs import strict_json

        obj, dumps = strict_json(obj), {"allow_nan": False, "default": float, **dumps}
    return write_text(path, json.dumps(obj, indent=indent, **dumps) + "\n")


def read_json(path):
    """The JSON at ``path``; :class:`~benchmarks.toolkit.BadInput` naming the file and the fix
    when there is none (``--reanalyse`` before any run)."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BadInput(
            f"no saved results at {path}: run the benchmark without --reanalyse "
            "first, or give the file that run wrote"
        ) from None
    except json.JSONDecodeError as exc:
        raise BadInput(
            f"{path} is not JSON ({exc.msg} at line {exc.lineno}): give the file "
            "a run of this benchmark wrote"
        ) from None


def cache_key(text: str) -> str:
    """16 hex digits of the SHA-256 of ``text``: the name of a cache entry."""
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class JsonCache(dict):
    """A dict kept in one JSON file (judgements, ladders), saved atomically by :meth:`save`.

    With a ``version`` (the judge's release, :func:`~benchmarks.toolkit.cvvdp_version`) the
    file is ``{"cvvdp_version": version, "jod": {...}}`` and a file of another version is not
    reused: its values came from another model. Without one it is the dict itself.
    """

    def __init__(self, path, *, version: str | None = None):
        self.path = Path(path)
        self.version = version
        data = json.loads(self.path.read_text()) if self.path.exists() else {}
        if version is not None:
            data = data.get("jod", {}) if data.get("cvvdp_version") == version else {}
        super().__init__(data)

    def save(self) -> None:
        data = (
            dict(self)
            if self.version is None
            else {"cvvdp_version": self.version, "jod": dict(self)}
        )
        write_json(self.path, data, indent=None)


def cached_arrays(path, make: Callable[[], dict]) -> dict[str, np.ndarray]:
    """The named arrays of the ``.npz`` at ``path``; ``make()`` computes and stores them
    (compressed, atomically) when it is absent."""
    path = Path(path)
    if path.exists():
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    arrays = make()
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: np.savez_compressed(tmp, **arrays))
    return arrays
