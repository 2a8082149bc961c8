"""The one fuzz mutator of the reader tests: a few random line edits of a real file's bytes."""

from __future__ import annotations

import random
from collections.abc import Sequence


def mutate(data: bytes, rng: random.Random, words: Sequence[bytes], tails: Sequence[bytes], *, bvh: bool) -> bytes:
    """``data`` with 1 to 4 of: a line deleted, repeated, a byte changed, a token replaced by one of
    ``words``, the file cut short, a line in capitals, one of ``tails`` appended, a line swapped with
    the last. ``bvh`` adds the BVH edits (braces dropped or added, spaces squashed, any line ending)."""
    lines = data.split(b"\n")
    for _ in range(rng.randint(1, 4)):
        i = rng.randrange(len(lines))
        kind = rng.randrange(9 if bvh else 8)
        line = lines[i]
        if kind == 0 and len(lines) > 1:
            del lines[i]
        elif kind == 1:
            lines.insert(i, lines[rng.randrange(len(lines))])
        elif kind == 2 and line:
            j = rng.randrange(len(line))
            lines[i] = line[:j] + bytes([rng.randrange(256)]) + line[j + 1 :]
        elif kind == 3:
            toks = line.split()
            if toks:
                toks[rng.randrange(len(toks))] = rng.choice(words)
                lines[i] = b" ".join(toks)
        elif kind == 4:
            lines = lines[:i] or [b""]  # truncate
        elif kind == 5:
            lines[i] = line.replace(b" ", b"") if bvh and rng.random() >= 0.5 else line.upper()
        elif kind == 6:
            lines[i] = line + b" " + rng.choice(tails)
        elif kind == 7 or not bvh:
            lines[i], lines[-1] = lines[-1], lines[i]
        else:
            lines[i] = line.replace(b"{", b"").replace(b"}", b"") if rng.random() < 0.5 else line + b"{"
    return rng.choice([b"\n", b"\r\n", b"\r"]).join(lines) if bvh else b"\n".join(lines)
