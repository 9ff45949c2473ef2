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

Letters bring a second way to stall: a loop of letters with no space in it (``xxxx``, or a corpus
ending ``hahaha`` at order 3) is endless yet never ends a word, so drawing "until K words are
out" would never stop. Letter text is therefore kept to the contexts from which an endless walk
meets a space again and again (those that reach a loop holding a space) in place of the live
ones; where there are none, to those that reach a dead end, whose restart ends a word with a new
line. Where neither exists every walk ends in a spaceless loop, and the text is refused with one
line as soon as its walk stands where no word can end any more: at once where no space can be
reached from any start, never while a word can still end. The stream is the same as before
except on a corpus whose old walk could run into such a loop.
"""
from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass

import numpy as np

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


def _live(successors: list[np.ndarray]) -> np.ndarray:
    """Contexts from which an endless walk exists: a context is dropped once every symbol after
    it leads to a dropped (or row-less) one, swept backward from the row-less ones so that each
    edge is looked at once (a long corpus is one long chain of contexts)."""
    left = [len(s) for s in successors]  # successors not yet dropped
    preds = _predecessors(successors)
    live = [n > 0 for n in left]
    todo = [c for c, ok in enumerate(live) if not ok]
    while todo:
        for c in preds[todo.pop()]:
            left[c] -= 1
            if left[c] == 0:
                live[c] = False
                todo.append(c)
    return np.array(live, bool)


def _predecessors(edges: list[np.ndarray]) -> list[list[int]]:
    """For each context, the contexts with an edge into it (once per edge)."""
    preds: list[list[int]] = [[] for _ in edges]
    for c, nxt in enumerate(edges):
        for d in nxt.tolist():
            preds[d].append(c)
    return preds


def _reaching(targets: list[bool], edges: list[np.ndarray]) -> list[bool]:
    """Contexts from which some path along ``edges`` reaches a target: one backward sweep."""
    preds = _predecessors(edges)
    seen = list(targets)
    todo = [c for c, t in enumerate(targets) if t]
    while todo:
        for c in preds[todo.pop()]:
            if not seen[c]:
                seen[c] = True
                todo.append(c)
    return seen


def _components(edges: list[np.ndarray]) -> list[int]:
    """Each context's strongly connected component (scipy's csgraph: no recursion, so the long
    chains of contexts a corpus makes are no trouble)."""
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components
    n = len(edges)
    src = np.repeat(np.arange(n), [len(e) for e in edges])
    dst = np.concatenate(edges).astype(np.int64) if n else np.zeros(0, np.int64)
    graph = sparse.csr_matrix((np.ones(src.size), (src, dst)), shape=(n, n))
    return connected_components(graph, connection="strong")[1].tolist()


def _spaced(model: NgramModel) -> list[bool]:
    """Letter contexts from which an endless walk meets a space again and again: those that
    reach a loop holding a space (a space between two contexts of one strongly connected
    component). Each has a successor among them, so a walk kept to them never stalls."""
    comp = _components(model.successors)
    loop_space = [any(s == " " and comp[d] == comp[c] for s, d in zip(syms, nxt.tolist()))
                  for c, (syms, nxt) in enumerate(zip(model.symbols, model.successors))]
    return _reaching(loop_space, model.successors)


def steering(model: NgramModel, letters: bool) -> np.ndarray:
    """The contexts a walk is kept to while it can be. Words: the live ones (every symbol is a
    word). Letters: the spaced ones, else those that reach a dead end; none where every walk
    ends in a loop without a space."""
    if not letters:
        return model.live
    good = _spaced(model)
    if not any(good):
        good = _reaching([not len(c) for c in model.counts], model.successors)
    return np.array(good, bool)


class _Walk:
    """The chain as one walk steers it: a symbol whose context is not in ``steer`` weighs 0
    unless nothing else does. A draw is :func:`installation.texture.markov.sample_next`'s (one
    uniform against the row's running sum), the sums made once per context rather than at every
    step and the uniforms taken in blocks of the same stream, so a seed gives the text that
    step-by-step ``sample_next`` gives."""

    def __init__(self, model: NgramModel, steer: np.ndarray, seed: int):
        self.symbols, self.edges = model.symbols, model.successors
        self.successors = [nxt.tolist() for nxt in model.successors]
        self.weights = [counts * steer[nxt] if steer[nxt].any() else counts
                        for counts, nxt in zip(model.counts, model.successors)]
        self.rows = [np.cumsum(w).tolist() for w in self.weights]
        starts = np.array([c.sum() for c in model.counts]) * (steer if steer.any() else 1)
        self.starts = np.cumsum(starts).tolist()
        self.can_start = starts > 0
        self.rng = np.random.default_rng(seed)
        self.block: list[float] = []

    def draw(self, cum: list[float]) -> int:
        if not self.block:
            self.block = self.rng.random(4096).tolist()[::-1]
        return min(bisect_right(cum, self.block.pop() * cum[-1]), len(cum) - 1)

    def restart(self) -> int:
        """A seen context drawn by how often it is followed, among the steered ones if any."""
        return self.draw(self.starts)

    def word_ends(self) -> list[bool]:
        """Contexts from which this walk can still end a letter word: by a space, or by a dead
        end (whose restart begins a new line)."""
        ends = [not len(w) or any(s == " " for s, x in zip(syms, w) if x > 0)
                for syms, w in zip(self.symbols, self.weights)]
        return _reaching(ends, [nxt[w > 0] for nxt, w in zip(self.edges, self.weights)])


def generate_text(model: NgramModel, words: int, letters: bool, seed: int = 0) -> str:
    """``words`` words of sampled text (letters drawn until that many words are out); a
    restart after a dead end begins a new line. Linear in the text: words are counted as the
    symbols come. Letters that can no longer end a word raise :class:`UserError`, which a walk
    kept to :func:`steering`'s contexts never meets."""
    steer = steering(model, letters)
    walk = _Walk(model, steer, seed)
    stalls = letters and not steer.any()  # else the walk, kept to steer, always ends words
    can_end = walk.word_ends() if stalls else [True] * len(model.contexts)
    # a context before a space can end a word, so where no start can the corpus has no space
    if not any(e for e, s in zip(can_end, walk.can_start) if s):
        raise UserError(f"the corpus has no space, so at --order {model.order} its letters loop "
                        "without ever ending a word; give a corpus with spaces between words")
    out: list[str] = []
    count, gap = 0, True  # words begun so far; whether the last symbol ended a word

    def emit(s: str) -> None:
        nonlocal count, gap
        out.append(s)
        if not letters:
            count += s != "\n"
        elif s in " \n":
            gap = True
        elif gap:
            count, gap = count + 1, False

    c = walk.restart()
    for s in model.contexts[c]:
        emit(s)
    # letters: draw until the K-th word has ended (a space or a new line after it)
    while count < words + (letters and not gap):
        if not can_end[c]:
            raise UserError(
                f"with --order {model.order} every walk of the letter chain ends in a loop "
                f"without a space, and this one did after {count - (not gap)} of {words} "
                "words; ask for fewer --words, try another --seed or use a lower --order")
        row = walk.rows[c]
        if not row:  # a dead end
            c = walk.restart()
            emit("\n")
            for s in model.contexts[c]:
                emit(s)
        else:
            k = walk.draw(row)
            emit(walk.symbols[c][k])
            c = walk.successors[c][k]
    return _first_words(out, words, letters)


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
