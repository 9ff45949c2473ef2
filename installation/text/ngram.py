"""Letter or word n-grams: counts of the symbol after each (N-1)-symbol context, sampled.

Each context is a state whose row holds the symbols seen after it, weighted by their counts,
and the next symbol is drawn by :func:`installation.texture.markov.sample_next`, the same step
the texture player takes over a frame's transitions. Only n-grams of the corpus are emitted.

A context seen only at the corpus end has no row: a dead end, like a clip's last frame. As the
future cost steers a texture away from frames that can only run into the dead end, the model
marks the contexts from which every walk ends (a backward fixed point over the context graph)
and never steps into one while another seen symbol exists. Only when every walk ends (a corpus
too short for its order to loop) is a dead end met; the text then restarts from a seen context
on a new line, so the junction is a break, never an unseen n-gram.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from installation.texture.markov import sample_next
from installation.errors import UserError


def tokenize(text: str, letters: bool) -> list[str]:
    """Words split on whitespace, or letters with every run of whitespace one space."""
    words = text.split()
    return list(" ".join(words)) if letters else words


@dataclass
class NgramModel:
    """Contexts (tuples of N-1 symbols) and, for each, the symbols seen after it."""

    order: int
    contexts: list[tuple[str, ...]]
    symbols: list[list[str]]  # per context: the symbols seen after it
    counts: list[np.ndarray]  # ... how often each was seen there
    successors: list[np.ndarray]  # ... the context each one leads to
    live: np.ndarray  # bool per context: some walk from it never reaches a dead end

    @classmethod
    def build(cls, tokens: list[str], order: int) -> "NgramModel":
        if order < 1:
            raise UserError(f"--order must be at least 1, got {order}")
        if not tokens:
            raise UserError("the corpus is empty; give a text with at least one word")
        if len(tokens) < order:
            raise UserError(f"the corpus has {len(tokens)} symbols, too few for order {order} "
                            f"(it needs at least {order}); lower --order or give a longer text")
        n = order - 1
        index: dict[tuple[str, ...], int] = {}
        seen: list[dict[str, int]] = []
        for p in range(n, len(tokens) + 1):  # the context at the very end has no successor
            ctx = tuple(tokens[p - n:p])
            if ctx not in index:
                index[ctx] = len(seen)
                seen.append({})
            if p < len(tokens):
                seen[index[ctx]][tokens[p]] = seen[index[ctx]].get(tokens[p], 0) + 1
        contexts = list(index)
        symbols = [list(row) for row in seen]
        counts = [np.array(list(row.values()), np.float64) for row in seen]
        # the context after symbol s is the n-gram's last n-1 symbols: always a seen context
        successors = [np.array([index[(c + (s,))[1:] if n else ()] for s in syms], np.int64)
                      for c, syms in zip(contexts, symbols)]
        return cls(order, contexts, symbols, counts, successors, _live(successors))

    def restart(self, rng: np.random.Generator) -> int:
        """A seen context drawn by how often it is followed, among the live ones where any are."""
        weight = np.array([c.sum() for c in self.counts]) * (self.live if self.live.any() else 1)
        return sample_next(np.arange(len(self.contexts)), weight, rng)

    def step(self, c: int, rng: np.random.Generator) -> int | None:
        """The index of the next symbol after context ``c`` (None at a dead end); a symbol that
        leads into a context from which every walk ends is drawn only when nothing else is."""
        if not self.symbols[c]:
            return None
        ok = self.live[self.successors[c]]
        weight = self.counts[c] * ok if ok.any() else self.counts[c]
        return sample_next(np.arange(len(weight)), weight, rng)


def _live(successors: list[np.ndarray]) -> np.ndarray:
    """Contexts from which an endless walk exists: repeatedly drop those whose every symbol
    leads to a dropped (or row-less) context."""
    live = np.array([len(s) > 0 for s in successors])
    changed = True
    while changed:
        changed = False
        for i, nxt in enumerate(successors):
            if live[i] and not live[nxt].any():
                live[i] = False
                changed = True
    return live


def generate_text(model: NgramModel, words: int, letters: bool, seed: int = 0) -> str:
    """``words`` words of sampled text (letters drawn until that many words are out); a
    restart after a dead end begins a new line."""
    rng = np.random.default_rng(seed)
    c = model.restart(rng)
    out: list[str] = list(model.contexts[c])
    # letters: draw until a further word has begun, so the last of the first K is whole
    while _word_count(out, letters) < words + letters:
        k = model.step(c, rng)
        if k is None:
            c = model.restart(rng)
            out.append("\n")
            out.extend(model.contexts[c])
        else:
            out.append(model.symbols[c][k])
            c = int(model.successors[c][k])
    return _first_words(out, words, letters)


def _word_count(out: list[str], letters: bool) -> int:
    return len("".join(out).split()) if letters else sum(s != "\n" for s in out)


def _first_words(out: list[str], words: int, letters: bool) -> str:
    """The first ``words`` words, the line breaks of restarts kept."""
    text = "".join(out) if letters else " ".join(out).replace(" \n ", "\n")
    lines, left = [], words
    for line in text.split("\n"):
        ws = line.split()[:left]
        left -= len(ws)
        if ws:
            lines.append(" ".join(ws))
        if left == 0:
            break
    return "\n".join(lines)
