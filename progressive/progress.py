"""A progress bar for the render loop (tqdm, on stderr)."""

from __future__ import annotations

from .result import ProgressEvent


class ProgressBar:
    """Shows spp against the predicted spp to converge, the estimate against the threshold, ETA.

    The bar's total is the spp at which the error is predicted to reach the threshold (error
    falls like 1/sqrt(spp)), so tqdm's own ETA is the time to converge.
    """

    def __init__(self, *, desc: str = "render", disable: bool = False):
        from tqdm.auto import tqdm

        self._bar = tqdm(total=1, desc=desc, unit="spp", disable=disable, dynamic_ncols=True,
                         bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} spp "
                                    "[{elapsed}<{remaining}{postfix}]")

    def __call__(self, event: ProgressEvent) -> None:
        bar = self._bar
        bar.total = max(event.predicted_spp, event.spp, 1)
        bar.n = event.spp
        err = "-" if event.estimated_error is None else f"{event.estimated_error:.4f}"
        post = f"pass {event.pass_index}, err {err}/{event.threshold:g}"
        if event.active_share < 1:
            post += f", active {event.active_share:.0%}"
        if event.done:
            post += f", {event.stop_reason}"
        bar.set_postfix_str(post, refresh=False)
        bar.refresh()
        if event.done:
            bar.close()
