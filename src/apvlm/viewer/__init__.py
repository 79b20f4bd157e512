"""Pages to look at runs in a browser: one HTML file per episode and one per sweep.

The files are self-contained (style, script and, by default, images inside) and open from disk
with no server and no network. :func:`write_episode_page` shows one episode folder;
:func:`write_sweep_page` summarises a sweep folder's ``results.jsonl`` and links one page per
episode.
"""

from __future__ import annotations

from apvlm.viewer.episode_page import EPISODE_PAGE, write_episode_page
from apvlm.viewer.errors import ViewerError

__all__ = ["EPISODE_PAGE", "SWEEP_PAGE", "ViewerError", "write_episode_page", "write_sweep_page", "wilson_interval"]


def __getattr__(name: str):
    # The sweep page is imported on first use so that the episode page does not pay for it.
    if name in ("write_sweep_page", "SWEEP_PAGE"):
        from apvlm.viewer import sweep_page

        return getattr(sweep_page, name)
    if name == "wilson_interval":
        from apvlm.viewer.summary import wilson_interval

        return wilson_interval
    raise AttributeError(name)
