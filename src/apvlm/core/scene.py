"""Scene files: the table-top scenes an episode runs on (TOML, validated).

A scene names the query, the accepted answers, the objects on the table and a goal view: the
other reference of the PE / OE / OSR metrics (``--reference goal``; by default they are measured
against the trial's derived reference view, :mod:`apvlm.episode.reference`).
``docs/scene-format.md`` documents every field (a test holds it to this module); this module
reads and checks it. Bad files fail with
:class:`~apvlm.core.errors.SceneError` naming the field and the reason.

Orientation conventions of the file: ``euler_deg`` are extrinsic xyz angles in degrees about
the base axes. For an object, the identity is the object standing upright with its opening
(for containers) facing up. For the ``[goal]`` view, the identity is an OpenCV camera frame
aligned with the base frame (looking along base +z), so a camera looking straight down is
``euler_deg = [180, 0, 0]``; tilting it by 35 degrees towards the robot (the paper's x rotation)
is ``[145, 0, 0]``.

Jitter: with a trial seed, each object group (a top-level object and what is inside it) is
shifted by a uniformly random offset of at most ``pos_m`` in the table plane and turned by at
most ``yaw_deg`` about the vertical through it; the goal view's position moves with the
target's group, its orientation stays as the file gives it (a yawed view is one no action of the
paper's spaces can take, so it would put an error into OE that no agent could remove).
"""

from __future__ import annotations

import re
import tomllib
from importlib import resources
from pathlib import Path
from typing import Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, FiniteFloat, ValidationError, field_validator, model_validator

from apvlm.core.catalogue import CATALOGUE
from apvlm.core.errors import SceneError
from apvlm.core.scene_rules import SIZE_RANGE_M, layout_problem
from apvlm.core.text import not_utf8

__all__ = [
    "CONTAINER_KINDS",
    "GEOMETRIC_KINDS",
    "OBJECT_KINDS",
    "TABLE_SURFACES",
    "Goal",
    "Jitter",
    "SceneObject",
    "Scene",
    "load_scene",
    "packaged_scenes",
]

ContainerKind = Literal["mug", "cup", "tin", "bowl"]
ContentKind = Literal["ball", "strawberry", "lego", "cube"]
DistractorKind = Literal["box", "cylinder"]
GEOMETRIC_KINDS: tuple[str, ...] = (*get_args(ContainerKind), *get_args(ContentKind), *get_args(DistractorKind))
"""The kinds built from plain primitives, in one flat colour each (the paper scenes' kinds)."""
OBJECT_KINDS: tuple[str, ...] = (*GEOMETRIC_KINDS, *CATALOGUE)
"""Every kind a scene file may name: the geometric ones, then the catalogue's (:mod:`apvlm.core.catalogue`)."""
CONTAINER_KINDS: tuple[str, ...] = (
    *get_args(ContainerKind),
    *(k.name for k in CATALOGUE.values() if k.role == "container"),
)
TableSurface = Literal["plain", "wood", "cloth"]
TABLE_SURFACES: tuple[str, ...] = get_args(TableSurface)
"""The table tops a scene may stand on: one flat colour (the paper scenes'), wood grain, or a woven cloth."""

# Size keys each kind takes, with defaults [m].
SIZE_DEFAULTS: dict[str, dict[str, float]] = {
    "mug": {"radius": 0.04, "height": 0.10, "wall": 0.005},
    "cup": {"radius": 0.04, "height": 0.11, "wall": 0.004},
    "tin": {"radius": 0.04, "height": 0.12, "wall": 0.002},
    "bowl": {"radius": 0.07, "height": 0.06, "wall": 0.005},
    "ball": {"radius": 0.0214},
    "strawberry": {"radius": 0.016},
    "lego": {"x": 0.032, "y": 0.016, "z": 0.0115},
    "cube": {"edge": 0.025},
    "box": {"x": 0.08, "y": 0.05, "z": 0.05},
    "cylinder": {"radius": 0.03, "height": 0.10},
    **{k.name: k.size for k in CATALOGUE.values()},
}

_Vec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SceneObject(_Strict):
    """One object on the table (docs/scene-format.md describes the fields)."""

    name: str = Field(min_length=1)
    kind: str
    pos: _Vec3 = (0.0, 0.0, 0.0)
    euler_deg: _Vec3 = (0.0, 0.0, 0.0)
    size: dict[str, FiniteFloat] = Field(default_factory=dict)
    rgba: tuple[float, float, float, float] | None = None
    colour: str | None = None
    inside: str | None = None
    target: bool = False

    @field_validator("kind")
    @classmethod
    def _known_kind(cls, value):
        if value not in SIZE_DEFAULTS:
            raise ValueError(
                f"unknown kind {value!r}; the geometric kinds are {list(GEOMETRIC_KINDS)}, "
                f"the catalogue's {list(CATALOGUE)}"
            )
        return value

    @field_validator("rgba")
    @classmethod
    def _rgba_range(cls, value):
        if value is not None and not all(0.0 <= c <= 1.0 for c in value):
            raise ValueError("each component must lie in [0, 1]")
        return value

    @model_validator(mode="after")
    def _size_keys(self):
        if self.colour is not None:
            entry = CATALOGUE.get(self.kind)
            if entry is None:
                raise ValueError(f"colour: a {self.kind} has no named colours (give rgba); catalogue kinds have")
            if self.rgba is not None:
                raise ValueError("colour: give colour or rgba, not both")
            entry.colour(self.colour)
        allowed = SIZE_DEFAULTS[self.kind]
        unknown = sorted(set(self.size) - set(allowed))
        if unknown:
            raise ValueError(f"size: unknown key(s) {unknown} for kind {self.kind!r}; allowed: {sorted(allowed)}")
        lo, hi = SIZE_RANGE_M
        bad = sorted(k for k, v in self.size.items() if not lo <= v <= hi)
        if bad:
            raise ValueError(f"size: {bad} must be positive numbers from {lo:g} to {hi:g} m")
        return self

    def dims(self) -> dict[str, float]:
        """Size with the kind's defaults filled in [m]."""
        return {**SIZE_DEFAULTS[self.kind], **self.size}

    def base_rgba(self) -> tuple[float, float, float, float] | None:
        """The colour the file asks for: its ``rgba``, or its named ``colour``'s, or the catalogue
        kind's default colour; None leaves a geometric kind its own colour."""
        entry = CATALOGUE.get(self.kind)
        if self.rgba is not None or entry is None:
            return self.rgba
        return entry.colour(self.colour).rgba


class Goal(_Strict):
    """The ideal view: camera position [m] and orientation (OpenCV axes, extrinsic xyz [deg])."""

    pos: _Vec3
    euler_deg: _Vec3 = (180.0, 0.0, 0.0)


class Jitter(_Strict):
    """Per-trial randomisation amplitudes."""

    pos_m: FiniteFloat = Field(default=0.02, ge=0.0, le=0.2)
    yaw_deg: FiniteFloat = Field(default=15.0, ge=0.0, le=180.0)


class Scene(_Strict):
    """A validated scene."""

    name: str = Field(min_length=1)
    query: str = Field(min_length=1)
    answers: tuple[str, ...] = ()
    description: str = ""
    table: TableSurface = "plain"
    objects: tuple[SceneObject, ...] = Field(min_length=1)
    goal: Goal | None = None
    jitter: Jitter = Jitter()

    @model_validator(mode="before")
    @classmethod
    def _catalogue_answers(cls, data):
        """A file without ``answers`` whose target is a catalogue kind takes the catalogue's."""
        if not isinstance(data, dict) or "answers" in data:
            return data
        targets = [o for o in data.get("objects", ()) if isinstance(o, dict) and o.get("target")]
        entry = CATALOGUE.get(targets[0].get("kind", "")) if len(targets) == 1 else None
        return {**data, "answers": entry.answers} if entry is not None else data

    @model_validator(mode="after")
    def _references(self):
        names = [o.name for o in self.objects]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"objects: duplicate name(s) {dupes}")
        by_name = {o.name: o for o in self.objects}
        for i, obj in enumerate(self.objects):
            if obj.inside is None:
                if "pos" not in obj.model_fields_set:  # else the default (0, 0, 0) would be "0 m from the base"
                    raise ValueError(
                        f"objects[{i}].pos: missing; an object on the table needs pos = [x, y, z], "
                        "or inside = the name of its container"
                    )
                continue
            host = by_name.get(obj.inside)
            if host is None:
                raise ValueError(f"objects[{i}].inside: no object named {obj.inside!r}")
            if host.kind not in CONTAINER_KINDS:
                raise ValueError(
                    f"objects[{i}].inside: {obj.inside!r} is a {host.kind}, not a container {list(CONTAINER_KINDS)}"
                )
            if host.inside is not None:
                raise ValueError(f"objects[{i}].inside: {obj.inside!r} is itself inside another object")
            if obj.kind in CONTAINER_KINDS:
                raise ValueError(f"objects[{i}].inside: containers cannot be placed inside containers")
        targets = [o.name for o in self.objects if o.target]
        if len(targets) != 1:
            raise ValueError(f"objects: exactly one object must have target = true (found {len(targets)})")
        if not self.answers:
            raise ValueError(
                "answers: missing; list the accepted answers (a target of a catalogue kind has them by default)"
            )
        problem = layout_problem(self)
        if problem:
            raise ValueError(problem)
        asked = [o.name for o in self.objects if o.kind in CONTAINER_KINDS and _names(self.query, o)]
        target = self.target
        if asked and target.inside not in asked:
            where = f"inside {target.inside!r}" if target.inside else "in no container"
            raise ValueError(
                f"objects[{names.index(target.name)}].inside: the query asks about {asked[0]!r}, "
                f"but the target {target.name!r} is {where}"
            )
        return self

    @property
    def target(self) -> SceneObject:
        """The object whose identity answers the query."""
        return next(o for o in self.objects if o.target)

    def accepts(self, answer: str) -> bool:
        """Whether ``answer`` matches an accepted answer.

        Both are normalised (lower case, punctuation to spaces, words split); an answer matches
        when an accepted answer's words appear in it consecutively ("A white golf ball." matches
        "golf ball"), unless the answer negates it ("no", "not", maybe with an article, just
        before the match).
        """
        words = _words(answer)
        for accepted in self.answers:
            target = _words(accepted)
            n = len(target)
            for i in range(len(words) - n + 1):
                if words[i : i + n] == target and not _negated(words[:i]):
                    return True
        return False

    def object(self, name: str) -> SceneObject:
        """The object called ``name``; :class:`SceneError` naming the scene's objects otherwise."""
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise SceneError(f"scene {self.name!r} has no object {name!r} (objects: {[o.name for o in self.objects]})")


_NEGATIONS = {"no", "not", "nor", "without", "never"}


def _negated(before: list[str]) -> bool:
    """Whether the words just before a match negate it ("not a", "no")."""
    rest = [w for w in before[-3:] if w not in {"a", "an", "the", "any"}]
    return bool(rest) and rest[-1] in _NEGATIONS


def _names(text: str, obj: SceneObject) -> bool:
    """Whether ``text`` names ``obj``, by its name, its kind or (a catalogue kind) what a person
    calls it, as whole words."""
    words = _words(text)
    entry = CATALOGUE.get(obj.kind)
    for name in {obj.name, obj.kind, *(entry.answers if entry else ())}:
        target = _words(name)
        if target and any(words[i : i + len(target)] == target for i in range(len(words) - len(target) + 1)):
            return True
    return False


def _words(text: str) -> list[str]:
    return re.sub(r"[^a-z0-9]+", " ", text.lower()).split()


def _format_error(source: str, error: ValidationError) -> str:
    first = error.errors()[0]
    loc = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in first["loc"]).replace(".[", "[")
    msg = first["msg"].removeprefix("Value error, ")
    where = f"{loc}: " if loc else ""
    more = f" (and {error.error_count() - 1} more)" if error.error_count() > 1 else ""
    return f"scene {source}: {where}{msg}{more}"


def scene_from_dict(data: dict, *, source: str = "<dict>") -> Scene:
    """Validate a parsed scene table."""
    try:
        return Scene.model_validate(data)
    except ValidationError as error:
        raise SceneError(_format_error(source, error)) from None


def packaged_scenes() -> dict[str, Path]:
    """Packaged scene names -> their files."""
    folder = resources.files("apvlm") / "scenes"
    return {Path(str(p)).stem: Path(str(p)) for p in sorted(folder.iterdir(), key=str) if str(p).endswith(".toml")}


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a packaged scene by name, or a scene file by path.

    Raises:
        SceneError: Unknown name, unreadable file, bad TOML, or a field that fails validation.
    """
    packaged = packaged_scenes()
    text = str(name_or_path)
    if text in packaged:
        path = packaged[text]
    else:
        path = Path(text).expanduser()
        if not path.is_file():
            raise SceneError(f"scene {text!r} is neither a packaged scene ({', '.join(packaged)}) nor an existing file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as error:
        raise SceneError(f"scene {path}: {not_utf8(error)}") from None
    except tomllib.TOMLDecodeError as error:
        raise SceneError(f"scene {path}: invalid TOML: {error}") from None
    except OSError as error:
        raise SceneError(f"scene {path}: cannot read: {error.strerror}") from None
    return scene_from_dict(data, source=str(path))
