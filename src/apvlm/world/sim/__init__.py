"""The MuJoCo simulation of the paper's table-top set-ups.

Rendering is headless by default: unless the user chose a backend, ``MUJOCO_GL`` is set to
``egl`` here, before any module of this package imports MuJoCo (which reads it at import time).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
