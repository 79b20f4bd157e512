"""Seeing the workspace: camera intrinsics, marker layout, detection and pose, the virtual grid and its overlay."""
