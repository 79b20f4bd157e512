"""Sampling a candidate scene for the generator (:mod:`apvlm.app.scene_generator`): what stands where.

A candidate is drawn from the catalogue (:mod:`apvlm.core.catalogue`) by a tier's knobs
(:data:`TIER_KNOBS`): a container (the *holder*) with the target inside, of a content kind the
container is meant for (its ``fits``), in one of the colours each kind comes in, on a plain,
wooden or cloth table, with an occluder, clutter and a look-alike decoy about it as the tier
says, laid out so that the scene checks (:mod:`apvlm.core.scene_rules`) pass. Nothing here
renders or checks what a view shows: the generator does that.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from apvlm.core.catalogue import CATALOGUE, LOOK_ALIKES, CatalogueKind
from apvlm.core.errors import ConfigError
from apvlm.core.geometry import euler_xyz_to_matrix
from apvlm.core.grading import mentions
from apvlm.core.scene import QUERY_KINDS, SIZE_DEFAULTS, TIERS
from apvlm.core.scene_rules import CLEARANCE_M, MAX_CONTENTS, envelope, packing

__all__ = ["TIER_KNOBS", "TierKnobs", "sample_scene", "tier_knobs"]


@dataclass(frozen=True)
class TierKnobs:
    """What makes the scenes of a tier hard (each range is sampled uniformly, ends included).

    Attributes:
        tilt_deg: (lo, hi) the holder's tilt from upright [deg]; (0, 0) stands it upright.
        openings: Which way a tilted holder's opening may face, seen from the robot:
            ``towards`` it, ``away`` from it, or to one ``side``.
        distance_m: (lo, hi) the holder's distance from the robot's base in the table plane [m].
        occluder: The chance of a box or cylinder standing between the robot and the holder.
        occluder_height_m: (lo, hi) its height [m].
        clutter: (lo, hi) other objects on the table (contents lying about, empty containers,
            boxes and cylinders).
        look_alike: The chance of a decoy, a distractor the target could be taken for (see
            the module docs for each query kind).
        look_alike_inside: The chance that the decoy is inside a second container rather than
            beside the holder (a which query's decoy is always inside another container).
        others: (lo, hi) the containers besides the holder of a which query.
        home_share: The most the home view may show of the target, as a share of the
            identifiability threshold: it shows less (1: every scene is hard from home).
    """

    tilt_deg: tuple[float, float]
    openings: tuple[Literal["towards", "away", "side"], ...]
    distance_m: tuple[float, float]
    occluder: float
    occluder_height_m: tuple[float, float]
    clutter: tuple[int, int]
    look_alike: float
    look_alike_inside: float
    others: tuple[int, int]
    home_share: float


TIER_KNOBS: dict[str, TierKnobs] = {
    "easy": TierKnobs(
        tilt_deg=(0.0, 0.0),
        openings=(),
        distance_m=(0.35, 0.5),
        occluder=0.0,
        occluder_height_m=(0.0, 0.0),
        clutter=(1, 2),
        look_alike=0.0,
        look_alike_inside=0.0,
        others=(1, 1),
        home_share=1.0,
    ),
    "medium": TierKnobs(
        tilt_deg=(15.0, 35.0),
        openings=("towards", "away", "side"),
        distance_m=(0.45, 0.6),
        occluder=0.5,
        occluder_height_m=(0.09, 0.13),
        clutter=(2, 3),
        look_alike=0.5,
        look_alike_inside=0.0,
        others=(1, 2),
        home_share=0.6,
    ),
    "hard": TierKnobs(
        tilt_deg=(35.0, 60.0),
        openings=("away", "side"),
        distance_m=(0.55, 0.68),
        occluder=1.0,
        occluder_height_m=(0.11, 0.16),
        clutter=(3, 5),
        look_alike=1.0,
        look_alike_inside=0.5,
        others=(2, 2),
        home_share=0.3,
    ),
}
"""The knobs of each tier of :data:`~apvlm.core.scene.TIERS`; ``easy`` stands the holder upright near the robot in the open."""

_TILTING = ("coffee_mug", "paper_cup", "plastic_cup", "tin_can", "glass_jar")
"""Containers a tier may tilt; a bowl and a box with its lid ajar stay upright."""
_PLAIN_COLOURS = {"white", "yellow", "orange", "blue", "green", "red", "pink", "black", "brown", "silver", "gold"}
"""Colours a colour query may ask about: those a person names without thinking (not brass, amber...)."""
_PRINTED = ("eraser", "aa_battery")
"""Kinds printed in other colours over much of them (a paper sleeve, a wrapper with a band), whose
colour is no one word: no colour query asks about them."""
_MERGING = ("eraser", "lego_brick")
"""Block-shaped kinds that packing stands side by side in a row, 1.5 mm apart: two read as one
bigger block (two bricks as a plate), so no count query counts them."""
_REGION_X = (-0.3, 0.3)
_REGION_Y = (0.15, 0.72)
"""Where objects stand [m]: under the 3D grid (x -0.3 to 0.3, y 0.1 to 0.7), within the reach bounds."""
_REACH = (0.22, 0.68)
_GAP_M = 0.015  # the least gap between two footprints we place
_PLACE_TRIES = 60
_BLOCK_COLOURS = (
    (0.20, 0.30, 0.70, 1.0),
    (0.75, 0.20, 0.15, 1.0),
    (0.85, 0.75, 0.30, 1.0),
    (0.25, 0.55, 0.30, 1.0),
    (0.55, 0.55, 0.58, 1.0),
    (0.45, 0.30, 0.20, 1.0),
)
"""The colours of the plain boxes and cylinders (occluders, clutter)."""
_CONTENTS = tuple(k for k in CATALOGUE.values() if k.role == "content")
_CONTAINERS = tuple(k for k in CATALOGUE.values() if k.role == "container")


def tier_knobs(name: str) -> TierKnobs:
    """The knobs of the tier ``name``; :class:`ConfigError` naming the tiers otherwise."""
    if name not in TIER_KNOBS:
        raise ConfigError(f"tier must be one of {', '.join(TIERS)}, not {name!r}")
    return TIER_KNOBS[name]


@dataclass(frozen=True)
class _Holder:
    """The container holding the target, as sampled: its object table, and where and how it stands."""

    obj: dict[str, Any]
    distance: float
    azimuth: float
    tilt: float
    opening: str | None

    @property
    def kind(self) -> CatalogueKind:
        return CATALOGUE[self.obj["kind"]]

    def describe(self) -> str:
        what = _spoken(self.obj["kind"])
        if not self.tilt:
            return f"an upright {what}, {self.distance:.2f} m from the robot"
        return f"{_a(what)} tilted {self.tilt:g} deg, {_OPENINGS[self.opening]}, {self.distance:.2f} m from the robot"


_OPENINGS = {
    "towards": "its opening towards the robot",
    "away": "its opening away from the robot",
    "side": "its opening to the side",
    None: "",
}


def sample_scene(
    rng: np.random.Generator, knobs: TierKnobs, *, query_kind: str, name: str, tier: str
) -> dict[str, Any]:
    """One candidate scene table (not yet checked) drawn with ``rng``, without ``answers`` (the
    query kind's defaults, :func:`~apvlm.core.scene.default_answers`) and ``difficulty`` (added
    once it passes the checks).

    Args:
        rng: The candidate's random stream.
        knobs: The tier's knobs.
        query_kind: One of :data:`~apvlm.core.scene.QUERY_KINDS`.
        name: The scene's name.
        tier: The tier's name, written into the scene.

    Raises:
        ConfigError: An unknown query kind.
    """
    if query_kind not in QUERY_KINDS:
        raise ConfigError(f"query kind must be one of {', '.join(QUERY_KINDS)}, not {query_kind!r}")
    layout = _Layout()
    target = _pick(rng, _target_kinds(query_kind, knobs))
    holder = _holder(rng, knobs, target, query_kind)
    layout.add(holder.obj)
    colour = _pick(rng, _colours(target, plain=query_kind == "colour"))
    objects = [
        holder.obj,
        {"name": target.name, "kind": target.name, "colour": colour, "inside": "holder", "target": True},
    ]
    if query_kind == "count":
        n = int(rng.integers(2, _room(target, holder.kind) + 1))
        objects += [_inside(rng, target, f"{target.name}_{i}", "holder") for i in range(2, n + 1)]
    noun = holder.kind.answers[0]
    extras = []
    if query_kind == "which":
        noun, others = _others(rng, knobs, holder, target, layout)
        objects += others
        extras.append(f"{sum(o.get('inside') is None for o in others)} other container(s)")
    if rng.uniform() < knobs.occluder:
        occluder = _occluder(rng, knobs, holder)
        if layout.fits(occluder):
            layout.add(occluder)
            objects.append(occluder)
            extras.append("an occluder in front")
    if query_kind != "which" and rng.uniform() < knobs.look_alike:
        extras += _place_decoy(rng, knobs, layout, holder, target, colour, query_kind, noun, objects)
    placed = 0
    for i in range(int(rng.integers(knobs.clutter[0], knobs.clutter[1] + 1))):
        obj = _clutter(rng, i, target, noun, holder.obj["kind"], containers=query_kind != "which")
        if layout.place_anywhere(rng, obj):
            objects.append(obj)
            placed += 1
    extras.append(f"{placed} other object(s)")
    return {
        "name": name,
        "description": f"{tier}: {holder.describe()}; {', '.join(extras)}",
        "query": _query(query_kind, noun, target),
        "query_kind": query_kind,
        "tier": tier,
        "table": _pick(rng, ["plain", "wood", "cloth"]),
        "objects": objects,
        "jitter": {"pos_m": 0.0, "yaw_deg": 0.0},
    }


def _query(query_kind: str, noun: str, target: CatalogueKind) -> str:
    if query_kind == "identity":
        return f"What is inside the {noun}?"
    if query_kind == "count":
        return f"How many {_PLURALS.get(target.name, target.answers[0] + 's')} are in the {noun}?"
    if query_kind == "colour":
        return f"What colour is the object in the {noun}?"
    return f"Which {noun} holds the {target.answers[0]}?"


_PLURALS = {"die": "dice", "aa_battery": "batteries", "ripe_strawberry": "strawberries"}
"""A count query's noun where it is not the kind's first answer with an s."""


def _pick(rng: np.random.Generator, items: Sequence[Any]) -> Any:
    return items[int(rng.integers(len(items)))]


def _spoken(kind: str) -> str:
    return kind.replace("_", " ")


def _a(phrase: str) -> str:
    return f"{'an' if phrase[:1] in tuple('aeiou') else 'a'} {phrase}"


def _colours(kind: CatalogueKind, *, plain: bool = False) -> list[str]:
    """The colours ``kind`` comes in; with ``plain``, only those a person names without thinking."""
    return [c.name for c in kind.colours if not plain or c.name in _PLAIN_COLOURS]


def _room(content: CatalogueKind, container: CatalogueKind) -> int:
    """How many objects of ``content`` fit side by side in ``container`` (0 to MAX_CONTENTS), as
    the scene checks pack them."""
    host, env = envelope(container.name, container.size), envelope(content.name, content.size)
    assert host.cavity_radius is not None and host.cavity_floor is not None  # a container
    if env.height > host.height - host.cavity_floor:
        return 0
    room = host.cavity_radius - CLEARANCE_M
    return max((n for n in range(1, MAX_CONTENTS + 1) if packing([env] * n)[1] <= room), default=0)


def _holders(target: CatalogueKind, knobs: TierKnobs, query_kind: str) -> list[str]:
    """The containers the target may go in: those it fits (two or more of it, for a count, and
    none for a kind whose objects merge when packed), and, in a tier that tilts, those it may
    tilt when there are any."""
    if query_kind == "count" and target.name in _MERGING:
        return []
    kinds = [k for k in target.fits if query_kind != "count" or _room(target, CATALOGUE[k]) >= 2]
    tilting = [k for k in kinds if k in _TILTING]
    return tilting if knobs.tilt_deg[1] > 0 and tilting else kinds


def _target_kinds(query_kind: str, knobs: TierKnobs) -> list[CatalogueKind]:
    """The content kinds a target of ``query_kind`` may be: for a colour query, those of more
    than one plain colour (else the kind would tell the colour) that are not printed in others;
    else those with a container (:func:`_holders`)."""
    if query_kind == "colour":
        return [k for k in _CONTENTS if len(_colours(k, plain=True)) > 1 and k.name not in _PRINTED]
    return [k for k in _CONTENTS if _holders(k, knobs, query_kind)]


def _holder(rng: np.random.Generator, knobs: TierKnobs, target: CatalogueKind, query_kind: str) -> _Holder:
    """The container the target goes in (:func:`_holders`), its distance, direction, tilt and
    opening drawn from the knobs."""
    kind = CATALOGUE[_pick(rng, _holders(target, knobs, query_kind))]
    distance = float(rng.uniform(*knobs.distance_m))
    azimuth = _azimuth(rng, distance)
    tilt, opening = 0.0, None
    if knobs.tilt_deg[1] > 0 and kind.name in _TILTING:
        tilt = float(round(rng.uniform(*knobs.tilt_deg)))
        opening = _pick(rng, knobs.openings)
    obj = _object(
        kind.name,
        name="holder",
        colour=_pick(rng, _colours(kind)),
        pos=(distance * math.cos(azimuth), distance * math.sin(azimuth)),
        euler=_holder_euler(rng, azimuth, tilt, opening),
    )
    return _Holder(obj, distance, azimuth, tilt, opening)


def _azimuth(rng: np.random.Generator, distance: float) -> float:
    """A direction from the robot's base [rad] that puts a point ``distance`` out well inside the region."""
    for _ in range(_PLACE_TRIES):
        a = float(rng.uniform(math.radians(35.0), math.radians(145.0)))
        x, y = distance * math.cos(a), distance * math.sin(a)
        if _REGION_X[0] + 0.05 <= x <= _REGION_X[1] - 0.05 and _REGION_Y[0] <= y <= _REGION_Y[1] - 0.04:
            return a
    return math.pi / 2


def _holder_euler(
    rng: np.random.Generator, azimuth: float, tilt: float, opening: str | None
) -> tuple[float, float, float]:
    """A container's ``euler_deg``: upright and turned at random; or tilted by ``tilt`` with its
    opening facing ``opening`` as seen from the robot (within 15 degrees). Turning the x-tilt
    [tilt, 0, 0] (opening towards base -y) by o + 90 degrees about z leans the opening towards
    the azimuth o."""
    if opening is None:
        return (0.0, 0.0, float(round(rng.uniform(-180.0, 180.0))))
    face = {"towards": 180.0, "away": 0.0, "side": _pick(rng, [-90.0, 90.0])}[opening]
    yaw = math.degrees(azimuth) + face + 90.0 + float(rng.uniform(-15.0, 15.0))
    return (tilt, 0.0, float(round((yaw + 180.0) % 360.0 - 180.0)))


def _object(
    kind: str,
    *,
    name: str,
    pos: tuple[float, float] = (0.0, 0.0),
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0),
    colour: str | None = None,
    size: dict[str, float] | None = None,
    rgba: tuple[float, float, float, float] | None = None,
) -> dict[str, Any]:
    """A top-level object's table, its fields in the order the file gives them (mm, whole degrees)."""
    obj: dict[str, Any] = {"name": name, "kind": kind}
    if colour is not None:
        obj["colour"] = colour
    obj["pos"] = [round(pos[0], 3), round(pos[1], 3), 0.0]
    if any(euler):
        obj["euler_deg"] = list(euler)
    if size is not None:
        obj["size"] = size
    if rgba is not None:
        obj["rgba"] = list(rgba)
    return obj


def _inside(rng: np.random.Generator, kind: CatalogueKind, name: str, host: str) -> dict[str, Any]:
    """An object of ``kind`` in one of its colours, inside the container ``host``."""
    return {"name": name, "kind": kind.name, "colour": _pick(rng, _colours(kind)), "inside": host}


def _others(
    rng: np.random.Generator, knobs: TierKnobs, holder: _Holder, target: CatalogueKind, layout: _Layout
) -> tuple[str, list[dict[str, Any]]]:
    """A which query's other containers, beside the holder, tilted as it is, and what is in them:
    its kind in the colours it does not have, or (half the time, or when it comes in too few
    colours) other kinds, each named by none of the others' names. One holds the decoy, when the
    knobs draw one (a look-alike of the target, or a content of another kind); the rest hold
    nothing or some other content. Returns the query's noun for the containers (the holder's
    when they are all of its kind, else "container") and the objects."""
    count = int(rng.integers(knobs.others[0], knobs.others[1] + 1))
    spare = [c for c in _colours(holder.kind) if c != holder.obj["colour"]]
    same = len(spare) >= count and rng.uniform() < 0.5
    if same:
        picks = [(holder.kind, str(c)) for c in rng.permutation(spare)[:count]]
    else:
        taken = [holder.kind]
        picks = []
        for _ in range(count):
            kinds = [
                k
                for k in _CONTAINERS
                if all(not _names(t.answers[0], k) and not _names(k.answers[0], t) for t in taken)
            ]
            kinds = [k for k in kinds if k.name in target.fits]
            if not kinds:
                break
            kind = _pick(rng, kinds)
            taken.append(kind)
            picks.append((kind, _pick(rng, _colours(kind))))
    objects: list[dict[str, Any]] = []
    decoy = rng.uniform() < knobs.look_alike
    for i, (kind, colour) in enumerate(picks, start=1):
        tilted = holder.tilt and kind.name in _TILTING
        euler = _holder_euler(rng, holder.azimuth, holder.tilt, holder.opening if tilted else None)
        other = _object(kind.name, name=f"other_{i}", colour=colour, euler=euler)
        if not layout.place_near(rng, other, holder.obj):
            continue
        objects.append(other)
        looks = [CATALOGUE[k] for k in LOOK_ALIKES.get(target.name, ()) if kind.name in CATALOGUE[k].fits]
        if decoy and looks:
            objects.append(_inside(rng, _pick(rng, looks), f"look_alike_{i}", other["name"]))
            decoy = False
        elif rng.uniform() < 0.5:
            fits = [k for k in _CONTENTS if k.name != target.name and kind.name in k.fits]
            objects.append(_inside(rng, _pick(rng, fits), f"content_{i}", other["name"]))
    return (holder.kind.answers[0] if same else "container"), objects


def _occluder(rng: np.random.Generator, knobs: TierKnobs, holder: _Holder) -> dict[str, Any]:
    """A box (its long side across the line of sight) or a cylinder, on the line from the
    robot's base to the holder, just in front of it."""
    height = round(float(rng.uniform(*knobs.occluder_height_m)), 3)
    if holder.obj["kind"] != "lidded_box" and rng.uniform() < 0.5:  # no plain box beside "the box"
        x, y = round(float(rng.uniform(0.06, 0.10)), 3), round(float(rng.uniform(0.03, 0.05)), 3)
        across = float(round((math.degrees(holder.azimuth) + 90.0) % 180.0))
        obj = _object("box", name="occluder", euler=(0.0, 0.0, across), size={"x": x, "y": y, "z": height})
    else:
        radius = round(float(rng.uniform(0.025, 0.04)), 3)
        obj = _object("cylinder", name="occluder", size={"radius": radius, "height": height})
    obj["rgba"] = list(_pick(rng, _BLOCK_COLOURS))
    back = _reach(holder.obj) + _reach(obj) + _GAP_M + float(rng.uniform(0.0, 0.02))
    x, y = holder.obj["pos"][0], holder.obj["pos"][1]
    obj["pos"] = [round(x - back * math.cos(holder.azimuth), 3), round(y - back * math.sin(holder.azimuth), 3), 0.0]
    return obj


def _place_decoy(
    rng: np.random.Generator,
    knobs: TierKnobs,
    layout: _Layout,
    holder: _Holder,
    target: CatalogueKind,
    colour: str,
    query_kind: str,
    noun: str,
    objects: list[dict[str, Any]],
) -> list[str]:
    """Place a decoy (:func:`_decoy`) beside the holder or inside a second container, appending
    its objects to ``objects``; the words the description takes for it ([] when none was placed)."""
    decoy = _decoy(rng, target, colour, query_kind)
    if decoy is None:
        return []
    if rng.uniform() < knobs.look_alike_inside:
        other = _second_holder(rng, decoy, noun)
        if other is not None and layout.place_near(rng, other, holder.obj):
            objects += [other, {**decoy, "inside": other["name"]}]
            return [f"{_a(_spoken(decoy['kind']))} in {_a(_spoken(other['kind']))}"]
        return []
    if layout.place_near(rng, decoy, holder.obj):
        objects.append(decoy)
        return [f"{_a(_spoken(decoy['kind']))} beside it"]
    return []


def _decoy(rng: np.random.Generator, target: CatalogueKind, colour: str, query_kind: str) -> dict[str, Any] | None:
    """What the target could be taken for, not yet placed: a look-alike kind, in the target's
    colour when it comes in it (identity); the target's kind in another colour (colour); one
    more of the target's kind (count). None when there is none."""
    if query_kind == "colour":
        others = [c for c in _colours(target, plain=True) if c != colour]
        return {"name": "look_alike", "kind": target.name, "colour": _pick(rng, others)} if others else None
    if query_kind == "count":
        return {"name": "look_alike", "kind": target.name, "colour": _pick(rng, _colours(target))}
    kinds = LOOK_ALIKES.get(target.name, ())
    if not kinds:
        return None
    kind = CATALOGUE[_pick(rng, kinds)]
    names = _colours(kind)
    return {"name": "look_alike", "kind": kind.name, "colour": colour if colour in names else _pick(rng, names)}


def _second_holder(rng: np.random.Generator, decoy: dict[str, Any], noun: str) -> dict[str, Any] | None:
    """An upright container for the decoy, one it fits and the query's ``noun`` does not name."""
    kinds = [k for k in CATALOGUE[decoy["kind"]].fits if not _names(noun, CATALOGUE[k])]
    if not kinds:
        return None
    kind = CATALOGUE[_pick(rng, kinds)]
    yaw = (0.0, 0.0, float(round(rng.uniform(-180.0, 180.0))))
    return _object(kind.name, name="look_alike_holder", euler=yaw, colour=_pick(rng, _colours(kind)))


def _clutter(
    rng: np.random.Generator, i: int, target: CatalogueKind, noun: str, holder_kind: str, *, containers: bool
) -> dict[str, Any]:
    """Something else on the table, not yet placed: a content lying about (not the target's kind
    nor a look-alike of it), an empty container the query's ``noun`` does not name (when
    ``containers``), or a plain box or cylinder."""
    name = f"clutter_{i + 1}"
    yaw = (0.0, 0.0, float(round(rng.uniform(-180.0, 180.0))))
    choice = rng.uniform()
    if choice < 0.45:
        shunned = {target.name, *LOOK_ALIKES.get(target.name, ())}
        kind = _pick(rng, [k for k in _CONTENTS if k.name not in shunned])
        return _object(kind.name, name=name, euler=yaw, colour=_pick(rng, _colours(kind)))
    if choice < 0.75 and containers:
        kind = _pick(rng, [k for k in _CONTAINERS if not _names(noun, k)])
        return _object(kind.name, name=name, euler=yaw, colour=_pick(rng, _colours(kind)))
    rgba = _pick(rng, _BLOCK_COLOURS)
    if holder_kind != "lidded_box" and rng.uniform() < 0.5:
        x, y, z = (round(float(rng.uniform(lo, hi)), 3) for lo, hi in ((0.04, 0.09), (0.03, 0.07), (0.03, 0.08)))
        return _object("box", name=name, euler=yaw, size={"x": x, "y": y, "z": z}, rgba=rgba)
    radius, height = round(float(rng.uniform(0.02, 0.035)), 3), round(float(rng.uniform(0.05, 0.12)), 3)
    return _object("cylinder", name=name, size={"radius": radius, "height": height}, rgba=rgba)


def _names(phrase: str, kind: CatalogueKind) -> bool:
    """Whether ``phrase`` (a query's noun) names a container of ``kind`` as the scene checks
    read a query: by the kind's name or one of its answers, as whole words."""
    return mentions(phrase, (kind.name, *kind.answers))


def _reach(obj: dict[str, Any]) -> float:
    """How far [m] a top-level object's footprint reaches from its axis on the table: its
    envelope (:func:`~apvlm.core.scene_rules.envelope`) turned by its ``euler_deg``, projected."""
    env = envelope(obj["kind"], {**SIZE_DEFAULTS[obj["kind"]], **obj.get("size", {})})
    prism = np.vstack([np.column_stack([env.outline, np.full(len(env.outline), z)]) for z in (0.0, env.top)])
    R = euler_xyz_to_matrix(np.deg2rad(obj.get("euler_deg", (0.0, 0.0, 0.0))))
    return float(np.max(np.linalg.norm((prism @ R.T)[:, :2], axis=1)))


class _Layout:
    """The footprints placed so far, as circles about the objects' axes, to place the next one clear of them."""

    def __init__(self) -> None:
        self.circles: list[tuple[float, float, float]] = []

    def add(self, obj: dict[str, Any]) -> None:
        self.circles.append((obj["pos"][0], obj["pos"][1], _reach(obj)))

    def fits(self, obj: dict[str, Any]) -> bool:
        """Whether ``obj`` at its ``pos`` stands in the region, within reach, clear of the others."""
        x, y, r = obj["pos"][0], obj["pos"][1], _reach(obj)
        if not (_REACH[0] <= math.hypot(x, y) <= _REACH[1]):
            return False
        if not (_REGION_X[0] <= x <= _REGION_X[1] and _REGION_Y[0] <= y <= _REGION_Y[1]):
            return False
        return all(math.hypot(x - cx, y - cy) > r + cr + _GAP_M for cx, cy, cr in self.circles)

    def place_near(self, rng: np.random.Generator, obj: dict[str, Any], near: dict[str, Any]) -> bool:
        """Put ``obj`` beside ``near`` where it fits (its ``pos`` set); False when it fits nowhere tried."""
        ring = _reach(near) + _reach(obj) + _GAP_M
        for _ in range(_PLACE_TRIES):
            a, r = float(rng.uniform(0.0, 2.0 * math.pi)), ring + float(rng.uniform(0.005, 0.05))
            obj["pos"] = [round(near["pos"][0] + r * math.cos(a), 3), round(near["pos"][1] + r * math.sin(a), 3), 0.0]
            if self.fits(obj):
                self.add(obj)
                return True
        return False

    def place_anywhere(self, rng: np.random.Generator, obj: dict[str, Any]) -> bool:
        """Put ``obj`` anywhere in the region where it fits (its ``pos`` set); False when it fits nowhere tried."""
        for _ in range(_PLACE_TRIES):
            obj["pos"] = [round(float(rng.uniform(*_REGION_X)), 3), round(float(rng.uniform(*_REGION_Y)), 3), 0.0]
            if self.fits(obj):
                self.add(obj)
                return True
        return False
