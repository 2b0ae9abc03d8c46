"""Figures of a render that more than one output draws: the convergence curve (``OUT.png``, and
the notebook's small copy, :mod:`progressive.notebook`).

Below :mod:`progressive.outputs` and :mod:`progressive.notebook`: it needs only the result and
the unit registry, so that a result's notebook display does not import the output writers (and,
through them, Mitsuba's adapter).
"""

from __future__ import annotations


def convergence_figure(result, *, figsize=(6, 4), dpi=100, compact: bool = False):
    """The convergence curve as a matplotlib ``Figure``: estimated error vs spp, log-log, with
    the threshold line. Made without pyplot, so that it leaves a notebook's backend alone.

    The unit (:mod:`progressive.units`) gives the y axis's label and scale and the title's
    metric. ``compact`` (a notebook's small copy): no title or legend, the unit's name as the
    y label, no labels on minor ticks."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter

    from .units import get_unit

    s = result.settings
    unit = get_unit(s.unit)
    pts = [(p.spp_total, p.estimated_error) for p in result.passes if p.estimated_error]
    fig = Figure(figsize=figsize, dpi=dpi)
    ax = fig.subplots()
    if pts:
        ax.loglog(*zip(*pts), "o-", label="estimated error (the stop's)")
    judged = (result.denoise or {}).get("passes", [])
    if judged:
        ax.loglog(
            [r["spp_total"] for r in judged],
            [r["estimated_error"] for r in judged],
            "s",
            mfc="none",
            label=f"denoised frame ({result.denoise['denoiser']}, SURE)",
        )
        raw = [(r["spp_total"], r["raw_error"]) for r in judged if r["raw_error"]]
        if raw:
            ax.loglog(*zip(*raw), "x", color="gray", label="raw frame")
    if not unit.log_axis:
        ax.set_yscale("linear")
    goal = f" ({s.quality:g} JOD)" if s.quality > 0 else ""
    ax.axhline(s.threshold, color="k", ls="--", label=f"threshold {s.threshold:.4g}{goal}")
    den_t = (result.denoise or {}).get("threshold", s.threshold)
    if judged and unit.better(den_t, s.threshold):
        # The denoised frame is held to the calibration's denoised table (its own threshold).
        ax.axhline(den_t, color="k", ls=":", label=f"denoised frame's threshold {den_t:.4g}")
    ax.set_xlabel("samples per pixel")
    ax.grid(True, which="both", alpha=0.3)
    if compact:
        ax.set_ylabel(f"estimate ({unit.name})")
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_minor_formatter(NullFormatter())
    else:
        ax.set_ylabel(unit.label)
        ax.set_title(f"{unit.title(s)}: {result.spp} spp, {result.stop_reason}")
        ax.legend()
    fig.tight_layout()
    return fig
