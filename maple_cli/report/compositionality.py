"""Task sketches and the paper's compositionality score f_comp (its eq. 3).

A sketch is the sequence of primitive names of one episode. For the edit distance each
non-atomic primitive type is one token, and each individual atomic call is a token of its
own (matching no other call, in the same sketch or another), which is how the paper
discourages atomic actions in the score.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from itertools import groupby

ATOMIC = frozenset({"atomic"})


def tokens(sketch: Sequence[str], tag: int, atomic: Collection[str] = ATOMIC) -> list[object]:
    """The sketch as edit-distance tokens; atomic calls become unique (tag, position) pairs."""
    return [(tag, i) if name in atomic else name for i, name in enumerate(sketch)]


def levenshtein(a: Sequence[object], b: Sequence[object]) -> int:
    """Minimum number of single-token insertions, deletions and substitutions from a to b."""
    if len(a) < len(b):
        a, b = b, a
    prev = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        cur = [i]
        for j, y in enumerate(b, 1):
            cur.append(min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (x != y)))
        prev = cur
    return prev[-1]


def f_comp(sketches: Sequence[Sequence[str]], atomic: Collection[str] = ATOMIC) -> float | None:
    """Mean over ordered pairs i != j of 1 - d_Lev(K_i, K_j) / max(|K_i|, |K_j|); None with
    fewer than two sketches (the score is not defined)."""
    n = len(sketches)
    if n < 2:
        return None
    toks = [tokens(s, i, atomic) for i, s in enumerate(sketches)]
    total = 0.0
    for i in range(n):
        for j in range(i + 1, n):  # the distance is symmetric: each pair stands for two
            longest = max(len(toks[i]), len(toks[j]))
            total += 1.0 if longest == 0 else 1.0 - levenshtein(toks[i], toks[j]) / longest
    return 2.0 * total / (n * (n - 1))


def show(sketch: Sequence[str], arrow: str = " → ") -> str:
    """A sketch for people: runs of one primitive folded, as in `atomic×12`."""
    parts = []
    for name, run in groupby(sketch):
        k = len(list(run))
        parts.append(f"{name}×{k}" if k > 1 else name)
    return arrow.join(parts) if parts else "(empty)"


def medoid(sketches: Sequence[Sequence[str]], atomic: Collection[str] = ATOMIC) -> tuple[int, int]:
    """(index, total distance) of the sketch with the lowest total edit distance to the
    others, over the tokens f_comp uses (paper, task-sketch transfer: the sketch extracted
    from a run); ties go to the earliest. Raises ValueError on an empty list."""
    if not sketches:
        raise ValueError("no sketches to choose from")
    toks = [tokens(s, i, atomic) for i, s in enumerate(sketches)]
    totals = [
        sum(levenshtein(toks[i], toks[j]) for j in range(len(toks)) if j != i)
        for i in range(len(toks))
    ]
    best = min(range(len(totals)), key=lambda i: (totals[i], i))
    return best, totals[best]
