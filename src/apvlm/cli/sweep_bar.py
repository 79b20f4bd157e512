"""The progress bar of ``apvlm eval``: episodes recorded of the sweep, running success rate, cost."""

from __future__ import annotations

from types import TracebackType

from tqdm import tqdm

from apvlm.app.sweep import SweepProgress

__all__ = ["SweepBar"]


class SweepBar:
    """A tqdm bar drawn from the sweep's :class:`~apvlm.app.sweep.SweepProgress` reports.

    Args:
        enabled: Draw it (``--no-progress`` turns it off).
    """

    def __init__(self, *, enabled: bool = True) -> None:
        self._enabled = enabled
        self._bar: tqdm | None = None

    def show(self, progress: SweepProgress) -> None:
        """Move the bar to ``progress`` (the first report sets its total and starting point)."""
        if self._bar is None:
            self._bar = tqdm(
                total=progress.total,
                initial=progress.recorded,
                unit="ep",
                disable=not self._enabled,
                dynamic_ncols=True,
            )
        else:
            self._bar.update(progress.recorded - self._bar.n)
        self._bar.set_postfix_str(f"SR {progress.success_rate:.2f}, cost ${progress.cost_usd:.2f}")

    def __enter__(self) -> SweepBar:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, tb: TracebackType | None) -> None:
        if self._bar is not None:
            self._bar.close()
