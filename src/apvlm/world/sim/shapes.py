"""An object's shape from its kind: the geometric kinds' primitives, or a catalogue kind's look.

:func:`make_shape` is what placement and the builder ask; the geometric kinds are built in
:mod:`apvlm.world.sim.objects`, the catalogue's in :mod:`apvlm.world.sim.catalogue_shapes`, and
both take what placement needs (footprint, height, cavity) from the kind's envelope
(:func:`apvlm.core.scene_rules.envelope`).
"""

from __future__ import annotations

from apvlm.core.catalogue import CATALOGUE
from apvlm.core.scene_rules import envelope
from apvlm.world.sim.catalogue_shapes import build_catalogue_kind
from apvlm.world.sim.objects import ObjectShape, geometric_built

__all__ = ["make_shape"]


def make_shape(
    kind: str, dims: dict[str, float], *, rgba: tuple[float, float, float, float] | None = None
) -> ObjectShape:
    """The procedural shape of an object ``kind`` with sizes ``dims`` [m]: its parts, and its envelope's numbers.

    Args:
        kind: A geometric kind or a catalogue kind (:mod:`apvlm.core.catalogue`).
        dims: Its sizes, the kind's defaults filled in [m].
        rgba: A catalogue kind's colour (its textures are shaded from it); None takes its
            default colour. A geometric kind's colour is set where it is drawn, not here.
    """
    entry = CATALOGUE.get(kind)
    if entry is None:
        built = geometric_built(kind, dims)
    else:
        built = build_catalogue_kind(kind, dims, rgba or entry.colour(None).rgba)
    env = envelope(kind, dims)
    return ObjectShape(
        built.parts,
        built.rgba,
        cavity_floor=env.cavity_floor,
        inner_radius=env.cavity_radius,
        opening_height=env.height if env.cavity_floor is not None else None,
        half_height=0.5 * env.height,
        footprint_radius=env.radius,
        specular=built.specular,
        details=built.details,
        looks=built.looks,
    )
