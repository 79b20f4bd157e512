"""Grading a reply: one grader per query kind, sharing how replies are read and what negates.

A scene's ``query_kind`` (:class:`apvlm.core.scene.Scene`) says what kind of answer its query
asks for, and :meth:`~apvlm.core.scene.Scene.accepts` hands the reply to that kind's grader:

- **identity** (:func:`names_answer`): the words of an accepted answer appear in the reply in
  a row, not negated ("A white golf ball." names "golf ball"; "not a golf ball" does not).
- **count** (:func:`grade_count`): the number the reply gives is the count: digits or number
  words ("3", "three"); "none", "nothing", "zero" and "no" before a word ("no marbles") give 0.
  The number given is the first, not negated, that comes before what is counted ("one die and
  three marbles" gives 3), or else the first not negated ("Not 2 but 3" gives 3).
- **colour** (:func:`grade_colour`): the first colour the reply names, not negated, is an
  accepted one, synonyms folded together (grey and gray, golden and gold, crimson and red, ...):
  "not blue but red" names red.
- **which** (:func:`grade_which`): the reply names the container that holds the target by
  something that tells it apart from the scene's other containers (its colour, its kind, its
  name, or colour and kind together: "the red cup" when the other cup is blue), not negated, and
  names no other container in such a way.

Reading a reply: lower case, everything but letters and digits turned into spaces, split into
words (a count is read clause by clause, split at ``. , ; : ! ?``, so that "No, three." is
three). A word is *negated* when, looking back at most three words and skipping the articles
``a``, ``an``, ``the`` and ``any``, the word before it is ``no``, ``not``, ``nor``, ``without``
or ``never``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

__all__ = [
    "COLOUR_WORDS",
    "Container",
    "colour_named",
    "count_given",
    "grade_colour",
    "grade_count",
    "grade_which",
    "mentions",
    "names_answer",
    "negated",
    "telling_answers",
    "telling_phrases",
    "words",
]

_NEGATIONS = frozenset({"no", "not", "nor", "without", "never"})
_SKIPPED = frozenset({"a", "an", "the", "any"})

_NUMBER_WORDS = (
    "zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
    "eleven", "twelve", "thirteen", "fourteen", "fifteen", "sixteen", "seventeen", "eighteen", "nineteen", "twenty",
)  # fmt: skip
_NUMBERS = {w: n for n, w in enumerate(_NUMBER_WORDS)}
_NOTHING = frozenset({"none", "nothing"})

COLOUR_WORDS: dict[str, str] = {
    **{c: c for c in ("red", "orange", "yellow", "green", "blue", "purple", "pink", "brown", "black", "white")},
    **{c: c for c in ("grey", "gold", "silver", "copper", "brass", "bronze", "aluminium", "amber", "beige")},
    "gray": "grey",
    "golden": "gold",
    "crimson": "red",
    "scarlet": "red",
    "navy": "blue",
    "violet": "purple",
    "silvery": "silver",
    "aluminum": "aluminium",
    "ivory": "white",
}
"""Every word read as a colour -> the colour it names (synonyms fold to one name)."""

_NOT_NAMES = frozenset({"can"})
"""Words that alone never name a container in a reply: "I can see" is no tin can."""


def words(text: str) -> list[str]:
    """``text`` in lower case, everything but letters and digits turned into spaces, split."""
    return re.sub(r"[^a-z0-9]+", " ", text.lower()).split()


def negated(before: Sequence[str]) -> bool:
    """Whether the words just before a match negate it ("not a", "no"; see the module docs)."""
    rest = [w for w in before[-3:] if w not in _SKIPPED]
    return bool(rest) and rest[-1] in _NEGATIONS


def _starts(haystack: Sequence[str], phrase: Sequence[str]) -> list[int]:
    """Where ``phrase`` (at least one word) occurs in ``haystack`` as consecutive words."""
    n = len(phrase)
    return [i for i in range(len(haystack) - n + 1) if n and list(haystack[i : i + n]) == list(phrase)]


def _finds(haystack: Sequence[str], phrase: Sequence[str]) -> bool:
    """Whether ``phrase`` occurs in ``haystack`` as consecutive words, not negated."""
    return any(not negated(haystack[:i]) for i in _starts(haystack, phrase))


def mentions(text: str, phrases: Iterable[str]) -> bool:
    """Whether ``text`` holds one of ``phrases`` as whole words in a row, negated or not (what a
    query is about, rather than what a reply answers)."""
    said = words(text)
    return any(_starts(said, words(phrase)) for phrase in phrases)


def names_answer(reply: str, answers: Sequence[str]) -> bool:
    """The identity grader: whether ``reply`` gives one of ``answers`` (its words in a row, not negated)."""
    said = words(reply)
    return any(_finds(said, words(answer)) for answer in answers)


def _plurals(phrase: list[str]) -> list[tuple[str, ...]]:
    """``phrase`` with its last word as it is and in its plural forms ("battery": "batteries")."""
    *head, last = phrase
    forms = {last, last + "s", last + "es"} | ({last[:-1] + "ies"} if last.endswith("y") else set())
    return [(*head, form) for form in sorted(forms)]


def count_given(reply: str, names: Sequence[str] = ()) -> int | None:
    """The number ``reply`` gives (see the module docs); None when it gives none.

    Args:
        reply: The reply.
        names: What the counted objects are called ("marble"); the first number, not negated,
            that comes right before one of them (at most two words between: "three red
            marbles") is the one given, so "one die and three marbles" gives 3. When no number
            comes before a name, the first number not negated.
    """
    phrases = [p for name in names if (w := words(name)) for p in _plurals(w)]
    first: int | None = None
    for clause in re.split(r"[.,;:!?]+", reply):
        said = words(clause)
        for i, word in enumerate(said):
            if negated(said[:i]):
                continue
            if word.isdigit():
                number = int(word)
            elif word in _NUMBERS:
                number = _NUMBERS[word]
            elif word in _NOTHING or (word == "no" and i + 1 < len(said)):
                number = 0
            else:
                continue
            after = said[i + 1 : i + 4 + max((len(p) for p in phrases), default=0)]
            between = [k for k in range(3) if not any(w.isdigit() or w in _NUMBERS for w in after[:k])]
            if any(tuple(after[k : k + len(p)]) == p for p in phrases for k in between):
                return number
            first = number if first is None else first
    return first


def grade_count(reply: str, count: int, names: Sequence[str] = ()) -> bool:
    """The count grader: whether the number ``reply`` gives (:func:`count_given`) is ``count``."""
    return count_given(reply, names) == count


def colour_named(text: str) -> str | None:
    """The first colour ``text`` names, not negated, by its folded name (``"gray"`` -> ``"grey"``); None if none."""
    said = words(text)
    for i, word in enumerate(said):
        if word in COLOUR_WORDS and not negated(said[:i]):
            return COLOUR_WORDS[word]
    return None


def grade_colour(reply: str, answers: Sequence[str]) -> bool:
    """The colour grader: whether the first colour ``reply`` names is one ``answers`` name."""
    named = colour_named(reply)
    return named is not None and named in {colour_named(a) for a in answers}


@dataclass(frozen=True)
class Container:
    """A container of a scene as a reply may name it.

    Attributes:
        name: Its name in the scene file.
        kinds: What it is called by kind (a catalogue kind's answers, or the geometric kind's name).
        colour: Its colour's name, or None when it has none (a geometric kind).
    """

    name: str
    kinds: tuple[str, ...]
    colour: str | None = None

    def kind_phrases(self) -> list[tuple[str, ...]]:
        """Its kind's names, as words."""
        return [tuple(words(k)) for k in self.kinds if words(k)]

    def colour_phrases(self) -> list[tuple[str, ...]]:
        """Its colour alone, then its colour before each of its kind's names, as words (the colour folded)."""
        if self.colour is None:
            return []
        colour = COLOUR_WORDS.get(self.colour, self.colour)
        return [(colour,), *((colour, *k) for k in self.kind_phrases())]

    def phrases(self) -> list[tuple[str, ...]]:
        """Every way a reply may name it, as words (colours folded): its name, each kind name,
        its colour, and its colour before each kind name."""
        named = [tuple(COLOUR_WORDS.get(w, w) for w in words(self.name))]
        return [p for p in (*named, *self.kind_phrases(), *self.colour_phrases()) if p]


def telling_phrases(holder: Container, others: Sequence[Container]) -> list[tuple[str, ...]]:
    """The ways of naming ``holder`` that name none of ``others``, in :meth:`Container.phrases` order."""
    taken = {p for other in others for p in other.phrases()}
    out: list[tuple[str, ...]] = []
    for phrase in holder.phrases():
        if phrase not in taken and phrase not in out and not (len(phrase) == 1 and phrase[0] in _NOT_NAMES):
            out.append(phrase)
    return out


def telling_answers(holder: Container, others: Sequence[Container]) -> list[str]:
    """What a person would answer to tell ``holder`` apart from ``others``: its kind's names that
    tell it apart, or, when none does, its colour before each kind name ("red plastic cup");
    [] when neither tells it apart."""
    telling = set(telling_phrases(holder, others))
    for phrases in (holder.kind_phrases(), holder.colour_phrases()[1:]):
        found = [" ".join(p) for p in phrases if p in telling]
        if found:
            return found
    return []


def grade_which(reply: str, holder: Container, others: Sequence[Container]) -> bool:
    """The which grader: whether ``reply`` names ``holder`` so as to tell it apart and names no other container so."""
    said = [COLOUR_WORDS.get(w, w) for w in words(reply)]

    def named(container: Container, rest: Sequence[Container]) -> bool:
        return any(_finds(said, p) for p in telling_phrases(container, rest))

    everyone = [holder, *others]
    return named(holder, others) and not any(named(other, [c for c in everyone if c is not other]) for other in others)
