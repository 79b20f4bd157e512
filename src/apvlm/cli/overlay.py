"""``apvlm overlay``: the Enhanced Observation on a user's own photograph, without a robot.

``apvlm overlay IMAGE --intrinsics FILE --markers FILE [--grid 3D|2D] [--no-labels] --out OUT.png``
detects the table's markers in the photo, estimates the camera pose from them and draws the
grid, so a real set-up's layout file and calibration can be checked by eye.

The intrinsics file is any form :func:`apvlm.perception.intrinsics_file.load_intrinsics` reads:
apvlm's TOML (``apvlm calibrate intrinsics``), OpenCV YAML/XML, or JSON. A file without the
image size takes it from the photo.

The photo is read as it is shown, turned by its EXIF orientation; a calibration describes the
sensor's pixels as stored, so when a turned phone photo no longer fits its calibration the error
says so and ``--ignore-orientation`` reads the pixels as stored. A truncated JPEG is refused.
When the marker fit's RMS corner reprojection error is above :data:`WARN_RMS_PX` or
:data:`WARN_RMS_FRACTION` of the markers' apparent side, whichever is larger, the overlay is
still written but a warning says the grid may be off (the intrinsics are not this camera's at
this resolution, or the layout file does not match the table). A right set-up fits to about
the corners' own noise: 0.2 px on a rendered photo, under a pixel on a sharp real one.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2

from apvlm.cli.errors import ImageError, NoMarkerError
from apvlm.cli.terminal_text import printable
from apvlm.perception.errors import IntrinsicsSizeError
from apvlm.perception.grid import grid_spec
from apvlm.perception.intrinsics_file import load_intrinsics
from apvlm.perception.marker_layout import load_layout
from apvlm.perception.observer import EnhancedObservation, EnhancedObserver
from apvlm.perception.photo import read_photo

__all__ = ["add_overlay_arguments", "overlay_command", "WARN_RMS_PX", "WARN_RMS_FRACTION"]

WARN_RMS_PX = 2.0
"""A marker fit worse than this RMS corner reprojection error [px] gets a warning (see the module docs)."""

WARN_RMS_FRACTION = 0.01
"""The warning's bound as a fraction of the fitted markers' mean apparent side, used when above :data:`WARN_RMS_PX`."""


def add_overlay_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``apvlm overlay`` (and its description) to its sub-command parser."""
    parser.description = __doc__.split("\n\n")[1]
    parser.add_argument("image", type=Path, help="the photograph (PNG, JPEG, ...)")
    parser.add_argument(
        "--intrinsics", type=Path, required=True, help="intrinsics file: apvlm TOML, OpenCV YAML/XML, or JSON"
    )
    parser.add_argument("--markers", type=Path, required=True, help="marker layout file (TOML or JSON)")
    parser.add_argument("--grid", choices=("3D", "2D"), default="3D", help="grid kind (default 3D)")
    parser.add_argument("--no-labels", action="store_true", help="grid without vertex labels (as 2DNA)")
    parser.add_argument(
        "--ignore-orientation",
        action="store_true",
        help="use a JPEG's pixels as stored, not turned by its EXIF orientation (a calibration describes them as stored)",
    )
    parser.add_argument("--out", type=Path, required=True, help="where to write the overlay PNG")
    parser.set_defaults(func=overlay_command)


def overlay_command(args: argparse.Namespace) -> int:
    """Run ``apvlm overlay``: write the overlay and one status line on stdout (and a warning on
    stderr for a poor marker fit); returns 0.

    Raises:
        PhotoError: The image cannot be read or is a truncated JPEG.
        ImageError: The output cannot be written.
        NoMarkerError: No layout marker was found in the photo, so there is no pose to draw with.
        apvlm.perception.errors.IntrinsicsFileError: The intrinsics file is invalid or not for this photo's size
            (saying when the photo's EXIF orientation turned it).
        apvlm.perception.errors.MarkerLayoutError: The layout file is invalid.
    """
    rgb = read_photo(args.image, ignore_orientation=args.ignore_orientation)
    height, width = rgb.shape[:2]
    try:
        intrinsics = load_intrinsics(args.intrinsics, image_size=(width, height))
    except IntrinsicsSizeError as error:
        raise _turned(error, args) from None
    layout = load_layout(args.markers)
    observer = EnhancedObserver(layout, grid_spec(args.grid))
    eo = observer.observe(rgb, intrinsics, None, labels=not args.no_labels)
    if eo.projection is None:  # source "none": no pose to draw the grid with
        raise NoMarkerError(
            f"{args.image}: no marker of {args.markers} ({layout.dictionary}, ids "
            f"{[m.id for m in layout.markers]}) found; check the dictionary and that markers are in view"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    try:
        ok = cv2.imwrite(str(args.out), cv2.cvtColor(eo.image, cv2.COLOR_RGB2BGR))
    except cv2.error:
        ok = False
    if not ok:
        raise ImageError(f"{args.out}: cannot write the overlay (use a .png or .jpg name in a writable folder)")
    visible = len(eo.projection.visible_ids)
    print(printable(f"wrote {args.out}: grid from {eo.note}; {visible} of {len(eo.grid)} vertices in the image"))
    warning = _poor_fit(eo)
    if warning:
        print(printable(f"apvlm: warning: {warning}"), file=sys.stderr)
    return 0


def _turned(error: IntrinsicsSizeError, args: argparse.Namespace) -> IntrinsicsSizeError:
    """The size error, saying so when the photo's EXIF orientation is what turned it off the calibration."""
    if args.ignore_orientation:
        return error
    stored_height, stored_width = read_photo(args.image, ignore_orientation=True).shape[:2]
    stored = (stored_width, stored_height)
    if stored == error.image_size:
        return error  # not turned: the calibration really is for another size
    shown = f"{error.image_size[0]}x{error.image_size[1]} px"
    if stored == error.calibrated_size:
        message = (
            f"{args.image} is {shown} as its EXIF orientation turns it, but {args.intrinsics} is for the "
            f"{stored[0]}x{stored[1]} px it stores: pass --ignore-orientation to use the pixels as stored"
        )
    else:
        message = (
            f"{error} (the photo is {shown} as its EXIF orientation turns it, {stored[0]}x{stored[1]} px as stored)"
        )
    return IntrinsicsSizeError(message, calibrated_size=error.calibrated_size, image_size=error.image_size)


def _poor_fit(eo: EnhancedObservation) -> str:
    """A warning when the marker fit's error is above the bound (see the module docs); "" otherwise."""
    estimate = eo.marker_estimate
    if estimate is None:
        return ""
    sides = [d.side_px for d in eo.detections if d.id in estimate.inlier_ids]
    bound = max(WARN_RMS_PX, WARN_RMS_FRACTION * sum(sides) / len(sides)) if sides else WARN_RMS_PX
    if estimate.rms_px <= bound:
        return ""
    return (
        f"the marker fit is poor: {estimate.rms_px:.1f} px rms, above {bound:.1f} px (the larger of "
        f"{WARN_RMS_PX:g} px and {WARN_RMS_FRACTION:.0%} of the markers' side), so the grid may be off; "
        "check that the intrinsics are this camera's at this resolution and the layout file matches the table"
    )
