"""The progress bar of ``apvlm scenes --generate``: scenes written, and candidates rejected so far."""

from __future__ import annotations

from types import TracebackType

from tqdm import tqdm

from apvlm.app.scene_generator import GenerationProgress

__all__ = ["GenerationBar"]


class GenerationBar:
    """A tqdm bar (on stderr) drawn from the generator's :class:`~apvlm.app.scene_generator.GenerationProgress` reports.

    Args:
        enabled: Draw it (``--no-progress`` turns it off).
    """

    def __init__(self, *, enabled: bool = True) -> None:
        self._enabled = enabled
        self._bar: tqdm | None = None

    def show(self, progress: GenerationProgress) -> None:
        """Move the bar to ``progress`` (the first report sets its total)."""
        if self._bar is None:
            self._bar = tqdm(total=progress.total, unit="scene", disable=not self._enabled, dynamic_ncols=True)
        self._bar.update(progress.written - self._bar.n)
        self._bar.set_postfix_str(f"rejected {sum(progress.rejected.values())}")

    def __enter__(self) -> GenerationBar:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, tb: TracebackType | None) -> None:
        if self._bar is not None:
            self._bar.close()
