"""References that the judge says are clearly better than any preset's target (issue 11, part 5).

A reference is two independent halves (different seed streams) of equal spp; the reference is
their sum. It is *clearly better than the target* when ColorVideoVDP scores one half against
the other at :data:`REFERENCE_JOD` (9.9) or more at every ppd of the run: each half is then a
second independent reference of the other, at half the samples, and the sum of both has half
their noise variance, so the reference itself is better still. Where a check fails, both halves
get as many samples again (new seeds) and the check is repeated, up to a cap.

Halves are kept as raw weighted sums (``PassSums``), not developed images: summed raw sums are one
longer render under any reconstruction filter, so a half can grow without bias. Cache:
``benchmarks/cache/judged_refs/<tag>.<key>.npz`` (git-ignored), where ``key`` hashes the scene's
identity (its dict, or its repository, commit and edits), the Mitsuba version and the seed; it
holds the sums, the spp, the render seconds and the last check, so an interrupted growth
resumes. The cache records the checks made; a later run at another ppd checks (and grows) again.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from benchmarks import toolkit as tk
from progressive import PassSums, pass_seed

CACHE_DIR = tk.CACHE_DIR / "judged_refs"
#: The issue's bar: a reference against a second independent one scores at least this.
REFERENCE_JOD = 9.9
REFERENCE_SEED = 0x11EF


@dataclass(frozen=True, eq=False)
class JudgedReference:
    """A reference (two halves as raw sums) and the judge's checks of it.

    Attributes
    ----------
    tag : str
        Scene name (and size).
    spp : int
        Samples per pixel of the reference, both halves together.
    seconds : float
        Render time of all its samples (cumulative over growth steps, also when cached).
    half_jod : dict
        ppd -> JOD of one half against the other, at the final spp.
    history : list
        (spp, ppd, JOD) of every check made, in order.
    """

    tag: str
    key: str
    spp: int
    seconds: float
    half_jod: dict
    history: list
    half_a: PassSums = field(repr=False)
    half_b: PassSums = field(repr=False)

    @property
    def image(self) -> np.ndarray:
        return (self.half_a + self.half_b).develop()

    @property
    def clearly_better(self) -> bool:
        return all(j >= REFERENCE_JOD for j in self.half_jod.values())


def cache_key(identity: str, mitsuba_version: str) -> str:
    return tk.cache_key(f"{identity}|mitsuba {mitsuba_version}|seed {REFERENCE_SEED}")


def _path(tag: str, identity: str, mitsuba_version: str, cache_dir: Path | None) -> Path:
    return Path(cache_dir or CACHE_DIR) / f"{tag}.{cache_key(identity, mitsuba_version)}.npz"


def _load(path: Path):
    with np.load(path, allow_pickle=False) as z:
        a = PassSums(z["a_weighted"], z["a_weight"])
        b = PassSums(z["b_weighted"], z["b_weight"])
        history = [tuple(row) for row in z["history"].tolist()]
        return a, b, int(z["spp_half"]), float(z["seconds"]), history, int(z["step"])


def _save(
    path: Path, a: PassSums, b: PassSums, spp_half: int, seconds: float, history, step: int
) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(
        tmp,
        a_weighted=a.weighted,
        a_weight=a.weight,
        b_weighted=b.weighted,
        b_weight=b.weight,
        spp_half=spp_half,
        seconds=seconds,
        step=step,
        history=np.asarray(history, dtype=float).reshape(-1, 3),
    )
    tmp.replace(path)


def _reference(tag, path: Path, spp_half, seconds, checks, history, a, b) -> JudgedReference:
    """The record of a reference as the cache file at ``path`` holds it."""
    return JudgedReference(
        tag, path.stem.split(".")[-1], 2 * spp_half, seconds, checks, history, a, b
    )


def _half_jod(judge, a: PassSums, b: PassSums, spp_half: int, history: list) -> float:
    """The halves' JOD at ``judge``'s display: the one ``history`` has at this spp, else judged
    now and added to it."""
    ppd = judge.protocol.ppd
    known = [q for n, p, q in history if n == 2 * spp_half and p == ppd]
    if known:
        return known[-1]
    q = judge.jod(a.develop(), b.develop())
    history.append((2 * spp_half, ppd, q))
    return q


def cached_reference(
    tag: str, identity: str, *, mitsuba_version: str, cache_dir: Path | None = None
) -> JudgedReference | None:
    """The reference :func:`judged_reference` grew and cached for this scene, as it is (no
    judge runs, nothing grows), or None where there is none: for a tool that judges against
    the references a judged run made and must not render an uncertified one in their place."""
    path = _path(tag, identity, mitsuba_version, cache_dir)
    if not path.exists():
        return None
    a, b, spp_half, seconds, history, _ = _load(path)
    last = {ppd: q for n, ppd, q in history if n == 2 * spp_half}
    return _reference(tag, path, spp_half, seconds, last, history, a, b)


def judged_reference(
    tag: str,
    identity: str,
    renderer,
    judges,
    *,
    start_spp: int,
    max_spp: int,
    render_pass,
    mitsuba_version: str,
    also=(),
    cache_dir: Path | None = None,
    log=None,
) -> JudgedReference:
    """The reference of one scene, grown until every judge in ``judges`` scores it clearly better.

    Parameters
    ----------
    tag, identity : str
        File-name tag, and the text that identifies the scene for the cache key.
    renderer : progressive.Renderer
    judges : list of benchmarks.judge.Judge
        The displays the reference must be clearly better at (each judge carries its ppd and
        luminance scale); it grows until every one scores >= :data:`REFERENCE_JOD`. Empty: no
        check.
    also : list of benchmarks.judge.Judge
        Displays checked and recorded at the final spp, without growing for them.
    start_spp, max_spp : int
        Reference spp (both halves) to start with and to stop growing at.
    render_pass : callable
        ``render_pass(renderer, spp, seed) -> PassSums`` (the controller's chunked pass).
    """
    path = _path(tag, identity, mitsuba_version, cache_dir)
    if path.exists():
        a, b, spp_half, seconds, history, step = _load(path)
    else:
        spp_half = max(1, start_spp // 2)
        start = time.perf_counter()
        a = render_pass(renderer, spp_half, pass_seed(REFERENCE_SEED, 1000))
        b = render_pass(renderer, spp_half, pass_seed(REFERENCE_SEED, 2000))
        # step numbers the growth passes, so that a resumed growth never reuses a seed.
        seconds, history, step = time.perf_counter() - start, [], 1
        _save(path, a, b, spp_half, seconds, history, step)
    while True:
        judged = len(history)
        checks = {j.protocol.ppd: _half_jod(j, a, b, spp_half, history) for j in judges}
        if len(history) > judged:  # only what is new: a cached reference's file stays untouched
            _save(path, a, b, spp_half, seconds, history, step)
        if log:
            log(
                f"reference {tag}: {2 * spp_half} spp, half vs half "
                + ", ".join(f"{q:.3f} JOD at {p:g} ppd" for p, q in checks.items())
            )
        if all(q >= REFERENCE_JOD for q in checks.values()) or 4 * spp_half > max_spp:
            break
        start = time.perf_counter()
        a = a + render_pass(renderer, spp_half, pass_seed(REFERENCE_SEED, 1000 + step))
        b = b + render_pass(renderer, spp_half, pass_seed(REFERENCE_SEED, 2000 + step))
        seconds += time.perf_counter() - start
        spp_half *= 2
        step += 1
        _save(path, a, b, spp_half, seconds, history, step)
    judged = len(history)
    checks.update({j.protocol.ppd: _half_jod(j, a, b, spp_half, history) for j in also})
    if len(history) > judged:
        _save(path, a, b, spp_half, seconds, history, step)
    return _reference(tag, path, spp_half, seconds, checks, history, a, b)
