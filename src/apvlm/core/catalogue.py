"""The catalogue: everyday objects a person names at a glance, with their real sizes, names and colours.

A scene file names a catalogue kind (``kind = "golf_ball"``) where it used to name a geometric
one (``kind = "ball"``, which still works): the simulator builds it to look like what it is
(world/sim/catalogue_shapes.py: the dimples of a golf ball, the studs of a brick, the pips of a
die), and the scene takes from here what a person would answer when asked what it is, and the
colours it comes in. Each kind's *form* is the geometric kind whose envelope
(:func:`apvlm.core.scene_rules.envelope`) holds it, so the scene checks and placement treat a
``golf_ball`` as the ball of its size, a ``coffee_mug`` as the mug of its size.

Sizes are the real objects' (a golf ball's 42.67 mm diameter, a 2 x 4 brick's 31.8 x 15.8 x 9.6 mm
plus its studs, an AA cell's 50.5 x 14.5 mm), in metres, in the keys of the form. Objects that
lie rather than stand (a key, a battery, a screw) take a block form: their length along the
object's x, lying on the table.

Answers are matched as a scene's ``answers`` are (:meth:`apvlm.core.scene.Scene.accepts`). They
name the object as a person would ("golf ball", "lego brick") and no more generally than a
look-alike would allow: "ball" is no answer for a golf ball, since a ping-pong ball is one too.

Look-alikes (:data:`LOOK_ALIKES`) are kinds a person could take for each other at a glance or
from afar (a white golf ball and a white ping-pong ball, a white die and a white eraser): the
scene generator (:mod:`apvlm.app.scene_generator`) stands one beside a container, or in another
container, so that a look from far away is not enough.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = ["CATALOGUE", "LOOK_ALIKES", "Colour", "CatalogueKind", "catalogue_kind"]


@dataclass(frozen=True)
class Colour:
    """A colour a kind comes in.

    Attributes:
        name: What a person calls it (``"red"``); the scene's ``colour`` field names it.
        rgba: Its base colour, components in [0, 1] (the kind's textures shade it).
        also: Other colour words a person looking at it would fairly use (a metal's: a silver
            coin is grey to many, a gold one yellow); a colour query accepts them too.
    """

    name: str
    rgba: tuple[float, float, float, float]
    also: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class CatalogueKind:
    """One kind of the catalogue.

    Attributes:
        name: The kind as a scene file names it (``golf_ball``).
        role: ``content`` (goes inside a container) or ``container``.
        form: The geometric kind whose envelope holds it (``ball``, ``mug``, ``box``...; ``crate``
            for a box with a lid).
        size: Its real size in the form's size keys [m] (the scene's ``size`` may change it).
        answers: What a person calls it; the scene's accepted answers when its target is this kind
            and the file gives none.
        colours: The colours it comes in; the first is its default.
        fits: For contents, the catalogue containers it is meant to go in (it fits their cavity
            at the real sizes of both).
        description: One line on what is built.
    """

    name: str
    role: Literal["content", "container"]
    form: str
    size: dict[str, float]
    answers: tuple[str, ...]
    colours: tuple[Colour, ...]
    fits: tuple[str, ...] = ()
    description: str = ""

    def colour(self, name: str | None) -> Colour:
        """The colour called ``name`` (None: the default); ValueError naming the choices otherwise."""
        if name is None:
            return self.colours[0]
        for colour in self.colours:
            if colour.name == name:
                return colour
        raise ValueError(f"a {self.name} comes in {[c.name for c in self.colours]}, not {name!r}")


_WHITE = Colour("white", (0.93, 0.93, 0.91, 1.0))
_CUPS = ("coffee_mug", "paper_cup", "plastic_cup", "tin_can", "cereal_bowl", "glass_jar", "lidded_box")
_WIDE = ("coffee_mug", "plastic_cup", "tin_can", "glass_jar", "lidded_box")

_KINDS = (
    # contents
    CatalogueKind(
        "golf_ball",
        "content",
        "ball",
        {"radius": 0.02134},
        ("golf ball", "golfball"),
        (_WHITE, Colour("yellow", (0.93, 0.88, 0.25, 1.0))),
        _CUPS,
        "a sphere of 42.7 mm with about 330 dimples in its surface",
    ),
    CatalogueKind(
        "ping_pong_ball",
        "content",
        "ball",
        {"radius": 0.020},
        ("ping pong ball", "pingpong ball", "table tennis ball", "ping pong"),
        (Colour("white", (0.97, 0.97, 0.96, 1.0)), Colour("orange", (0.98, 0.50, 0.10, 1.0))),
        _CUPS,
        "a smooth matte sphere of 40 mm with a printed star and seam",
    ),
    CatalogueKind(
        "marble",
        "content",
        "ball",
        {"radius": 0.008},
        ("marble", "glass marble"),
        (
            Colour("blue", (0.15, 0.35, 0.85, 1.0)),
            Colour("green", (0.10, 0.60, 0.30, 1.0)),
            Colour("red", (0.80, 0.12, 0.12, 1.0)),
        ),
        _CUPS,
        "a glossy glass sphere of 16 mm with a coloured swirl",
    ),
    CatalogueKind(
        "ripe_strawberry",
        "content",
        "strawberry",
        {"radius": 0.013},
        ("strawberry",),
        (Colour("red", (0.80, 0.06, 0.08, 1.0)),),
        _CUPS,
        "a heart-shaped berry 26 mm wide with yellow seeds in pits and a green calyx of leaves",
    ),
    CatalogueKind(
        "lego_brick",
        "content",
        "lego",
        {"x": 0.0318, "y": 0.0158, "z": 0.0096},
        ("lego brick", "lego", "lego block", "lego piece", "toy brick"),
        (
            Colour("red", (0.78, 0.07, 0.07, 1.0)),
            Colour("blue", (0.05, 0.30, 0.75, 1.0)),
            Colour("yellow", (0.98, 0.80, 0.04, 1.0)),
            Colour("green", (0.05, 0.55, 0.20, 1.0)),
            Colour("white", (0.95, 0.95, 0.95, 1.0)),
            Colour("black", (0.08, 0.08, 0.09, 1.0)),
        ),
        _CUPS,
        "a glossy 2 x 4 brick with eight studs, LEGO on each",
    ),
    CatalogueKind(
        "die",
        "content",
        "cube",
        {"edge": 0.016},
        ("die", "dice"),
        (_WHITE, Colour("red", (0.80, 0.08, 0.08, 1.0))),
        _CUPS,
        "a 16 mm cube with one to six pips on its faces, opposite faces summing to seven",
    ),
    CatalogueKind(
        "coin",
        "content",
        "cylinder",
        {"radius": 0.01163, "height": 0.00233},
        ("coin",),
        (
            Colour("gold", (0.85, 0.68, 0.25, 1.0), ("yellow",)),
            Colour("silver", (0.78, 0.78, 0.80, 1.0), ("grey",)),
            Colour("copper", (0.72, 0.40, 0.22, 1.0), ("brown", "orange")),
        ),
        _CUPS,
        "a metal disc of 23.3 mm with a raised rim, a relief and a reeded edge",
    ),
    CatalogueKind(
        "key",
        "content",
        "box",
        {"x": 0.056, "y": 0.024, "z": 0.0025},
        ("key",),
        (
            Colour("brass", (0.80, 0.65, 0.30, 1.0), ("gold", "yellow")),
            Colour("silver", (0.75, 0.76, 0.78, 1.0), ("grey",)),
        ),
        _WIDE,
        "a flat key lying on its side: a round bow with a hole, and a blade with cut teeth",
    ),
    CatalogueKind(
        "aa_battery",
        "content",
        "box",
        {"x": 0.0505, "y": 0.0145, "z": 0.0145},
        ("battery", "aa battery", "double a battery", "aa cell"),
        (
            Colour("black", (0.10, 0.10, 0.11, 1.0)),
            Colour("green", (0.10, 0.50, 0.20, 1.0)),
            Colour("blue", (0.10, 0.25, 0.70, 1.0)),
        ),
        _CUPS,
        "an AA cell lying on its side: a printed wrapper with a copper band, a + terminal and a flat - end",
    ),
    CatalogueKind(
        "eraser",
        "content",
        "box",
        {"x": 0.043, "y": 0.019, "z": 0.011},
        ("eraser", "rubber", "rubber eraser"),
        (Colour("white", (0.95, 0.95, 0.93, 1.0)), Colour("pink", (0.95, 0.55, 0.62, 1.0))),
        _CUPS,
        "a block of rubber with a printed paper sleeve round its middle",
    ),
    CatalogueKind(
        "walnut",
        "content",
        "cylinder",
        {"radius": 0.0165, "height": 0.030},
        ("walnut", "nut"),
        (Colour("brown", (0.62, 0.45, 0.28, 1.0)),),
        _CUPS,
        "a wrinkled shell of 33 mm with a seam round it",
    ),
    CatalogueKind(
        "screw",
        "content",
        "box",
        {"x": 0.040, "y": 0.008, "z": 0.008},
        ("screw", "wood screw", "metal screw"),
        (
            Colour("silver", (0.72, 0.73, 0.75, 1.0), ("grey",)),
            Colour("brass", (0.80, 0.65, 0.30, 1.0), ("gold", "yellow")),
        ),
        _CUPS,
        "a 40 mm wood screw lying on its side: a head with a cross slot, a threaded shank and a point",
    ),
    # containers
    CatalogueKind(
        "coffee_mug",
        "container",
        "mug",
        {"radius": 0.041, "height": 0.095, "wall": 0.005},
        ("mug", "coffee mug"),
        (
            Colour("white", (0.94, 0.94, 0.92, 1.0)),
            Colour("red", (0.72, 0.10, 0.10, 1.0)),
            Colour("blue", (0.12, 0.28, 0.62, 1.0)),
            Colour("green", (0.20, 0.50, 0.32, 1.0)),
            Colour("black", (0.10, 0.10, 0.11, 1.0)),
        ),
        description="a glazed ceramic mug with a handle and a printed band",
    ),
    CatalogueKind(
        "paper_cup",
        "container",
        "cup",
        {"radius": 0.040, "height": 0.095, "wall": 0.002},
        ("paper cup", "cup", "coffee cup"),
        (Colour("white", (0.95, 0.94, 0.90, 1.0)), Colour("brown", (0.68, 0.52, 0.36, 1.0))),
        description="a tapered paper cup with a rolled rim, a printed pattern and a seam",
    ),
    CatalogueKind(
        "plastic_cup",
        "container",
        "cup",
        {"radius": 0.047, "height": 0.115, "wall": 0.002},
        ("plastic cup", "cup", "party cup"),
        (Colour("red", (0.80, 0.08, 0.10, 1.0)), Colour("blue", (0.10, 0.30, 0.80, 1.0))),
        description="a glossy party cup: coloured outside, white inside, with ridges round it",
    ),
    CatalogueKind(
        "tin_can",
        "container",
        "tin",
        {"radius": 0.037, "height": 0.110, "wall": 0.002},
        ("tin", "tin can", "can"),
        (Colour("aluminium", (0.78, 0.79, 0.81, 1.0), ("silver", "grey")),),
        description="an open can of brushed aluminium with beads round its wall and rolled rims",
    ),
    CatalogueKind(
        "cereal_bowl",
        "container",
        "bowl",
        {"radius": 0.075, "height": 0.060, "wall": 0.005},
        ("bowl", "cereal bowl"),
        (Colour("white", (0.95, 0.94, 0.91, 1.0)), Colour("blue", (0.25, 0.45, 0.75, 1.0))),
        description="a glazed ceramic bowl with a foot ring and a painted rim",
    ),
    CatalogueKind(
        "glass_jar",
        "container",
        "tin",
        {"radius": 0.040, "height": 0.100, "wall": 0.003},
        ("jar", "glass jar", "mason jar"),
        (Colour("blue", (0.30, 0.55, 0.75, 1.0)), Colour("amber", (0.65, 0.38, 0.12, 1.0), ("orange", "brown"))),
        description="a tinted glass jar (opaque: segmentation cannot see through glass) with a screw thread",
    ),
    CatalogueKind(
        "lidded_box",
        "container",
        "crate",
        {"x": 0.110, "y": 0.085, "z": 0.060, "wall": 0.003},
        ("box", "cardboard box"),
        (Colour("brown", (0.66, 0.50, 0.32, 1.0)), Colour("white", (0.92, 0.91, 0.88, 1.0))),
        description="a cardboard box with its hinged lid ajar (open 35 degrees)",
    ),
)

CATALOGUE: dict[str, CatalogueKind] = {k.name: k for k in _KINDS}
"""Every catalogue kind by name, contents first."""


_LOOK_ALIKE_PAIRS = (
    ("golf_ball", "ping_pong_ball"),  # two white balls of 43 and 40 mm: only the dimples tell them apart
    ("die", "eraser"),  # a small white block
    ("eraser", "lego_brick"),  # a white block of about the size
    ("coin", "key"),  # a flat piece of yellow metal
    ("key", "screw"),  # a small piece of metal lying on its side
    ("screw", "aa_battery"),  # a metal rod lying on its side
    ("marble", "golf_ball"),  # a ball, the smaller further off
    ("walnut", "ripe_strawberry"),  # a round thing of 26 to 33 mm with a wrinkled or seeded skin
)

LOOK_ALIKES: dict[str, tuple[str, ...]] = {
    k.name: tuple(
        sorted({b for a, b in _LOOK_ALIKE_PAIRS if a == k.name} | {a for a, b in _LOOK_ALIKE_PAIRS if b == k.name})
    )
    for k in _KINDS
    if any(k.name in pair for pair in _LOOK_ALIKE_PAIRS)
}
"""Content kinds -> the content kinds a person could take them for (see the module docs); both ways."""


def catalogue_kind(name: str) -> CatalogueKind | None:
    """The catalogue kind called ``name``; None for a geometric kind (``ball``) or an unknown name."""
    return CATALOGUE.get(name)
