"""Checkpoints: the accumulated raw sums and the loop state, written atomically after a pass."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from metric_core.io import atomic_write

from .errors import CheckpointMismatch, CheckpointUnreadable
from .renderer import PassSums
from .result import PassRecord

FORMAT_VERSION = 1


@dataclass(frozen=True)
class Checkpoint:
    """The state needed to continue a render exactly where it stopped."""

    sums: PassSums
    spp: int
    pass_index: int
    passes: tuple
    seed: int
    key: str  # settings sampling hash + scene key + film size
    extra: dict | None = None  # mode-specific arrays (the adaptive controller's region state)

    def save(self, path) -> Path:
        path = Path(path)
        meta = {
            "version": FORMAT_VERSION,
            "spp": self.spp,
            "pass_index": self.pass_index,
            "seed": self.seed,
            "key": self.key,
            "passes": [list(p) for p in self.passes],
        }
        extra = {f"extra_{k}": v for k, v in (self.extra or {}).items()}
        if self.sums.extra is not None:
            extra["channel_sums"] = self.sums.extra  # the film's other channels (AOVs, alpha)
        if self.sums.features is not None:
            extra["features"] = self.sums.features

        def write(tmp):
            with open(tmp, "wb") as f:
                np.savez(
                    f,
                    weighted=self.sums.weighted,
                    weight=self.sums.weight,
                    meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
                    **extra,
                )
                f.flush()
                os.fsync(f.fileno())  # the rename must never expose a file still in flight

        atomic_write(path, write)
        return path

    @classmethod
    def load(cls, path, *, key: str) -> Checkpoint:
        """Load a checkpoint, refusing one made for other settings, another scene or size.

        Raises :class:`~progressive.errors.CheckpointUnreadable` or
        :class:`~progressive.errors.CheckpointMismatch` (both ``ValueError``).
        """
        path = Path(path)
        try:
            with np.load(path) as data:
                meta = json.loads(bytes(data["meta"]).decode())
                sums = PassSums(
                    data["weighted"].copy(),
                    data["weight"].copy(),
                    data["features"].copy() if "features" in data.files else None,
                    extra=data["channel_sums"].copy() if "channel_sums" in data.files else None,
                )
                extra = {
                    k[len("extra_") :]: data[k].copy() for k in data.files if k.startswith("extra_")
                }
        except FileNotFoundError:
            raise
        except Exception as exc:  # a truncated or foreign file
            raise CheckpointUnreadable(
                f"checkpoint {path} is unreadable ({type(exc).__name__}); delete it to start over"
            ) from None
        if meta.get("version") != FORMAT_VERSION:
            raise CheckpointUnreadable(
                f"checkpoint {path} has format {meta.get('version')}, "
                f"expected {FORMAT_VERSION}; delete it to start over"
            )
        if meta["key"] != key:
            raise CheckpointMismatch(
                f"checkpoint {path} was made with other settings or another "
                "scene; use the same scene, seed and settings, or delete it "
                "to start over"
            )
        passes = tuple(PassRecord(*p) for p in meta["passes"])
        return cls(
            sums,
            int(meta["spp"]),
            int(meta["pass_index"]),
            passes,
            int(meta["seed"]),
            meta["key"],
            extra or None,
        )
