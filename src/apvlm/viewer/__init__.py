"""Pages to look at runs in a browser: one HTML file per episode and one per sweep.

The files are self-contained (style, script and, by default, images inside) and open from disk
with no server and no network. :func:`write_episode_page` shows one episode folder;
:func:`write_sweep_page` summarises a sweep folder's ``results.jsonl`` and links one page per
episode.
"""

from __future__ import annotations

from apvlm.viewer.episode_page import EPISODE_PAGE, write_episode_page
from apvlm.viewer.errors import ViewerError
from apvlm.viewer.sweep_page import SWEEP_PAGE, write_sweep_page

__all__ = ["EPISODE_PAGE", "SWEEP_PAGE", "ViewerError", "write_episode_page", "write_sweep_page"]
