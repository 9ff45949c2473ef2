"""N-gram text: only seen n-grams, counts followed, dead ends avoided or restarted, letter loops
without a space avoided or refused, linear in the text, bad input."""
from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from helpers import run_cli
from installation.errors import UserError
from installation.text import NgramModel, generate_text, ngram, tokenize
from installation.texture.markov import sample_next


def _corpus(seed: int = 0, words: int = 3000) -> str:
    """A procedural text from a known word chain: after 'the' comes 'cat' 3 times in 4."""
    rng = np.random.default_rng(seed)
    nouns = ["cat", "dog", "bird", "fish"]
    out = []
    for _ in range(words // 4):
        noun = "cat" if rng.random() < 0.75 else str(rng.choice(nouns[1:]))
        out += ["the", noun, str(rng.choice(["sat", "ran", "slept"])), "and"]
    return " ".join(out)


def _ngrams(seq, n):
    return {tuple(seq[i:i + n]) for i in range(len(seq) - n + 1)}


def test_sample_next_follows_weights_and_never_picks_a_zero():
    rng = np.random.default_rng(1)
    dst = np.array([10, 11, 12, 13])
    draws = Counter(sample_next(dst, np.array([0.0, 1.0, 3.0, 0.0]), rng) for _ in range(8000))
    assert set(draws) == {11, 12}
    assert draws[12] / 8000 == pytest.approx(0.75, abs=0.02)


@pytest.mark.parametrize("letters, order", [(False, 2), (False, 3), (True, 3), (True, 5)])
def test_only_seen_ngrams_and_exactly_k_words(letters, order):
    text = _corpus()
    tokens = tokenize(text, letters)
    model = NgramModel.build(tokens, order)
    out = generate_text(model, 200, letters, seed=7)
    assert len(out.split()) == 200 and "\n" not in out  # this corpus loops: no restart
    seq = list(out) if letters else out.split()
    seen = _ngrams(tokens, order)
    got = _ngrams(seq, order)
    if letters:  # the last word is cut at its end: its final n-gram may lack the space after
        got = _ngrams(seq[:-1], order)
    assert got <= seen
    assert generate_text(model, 200, letters, seed=7) == out
    assert generate_text(model, 200, letters, seed=8) != out


def test_counts_are_followed():
    model = NgramModel.build(tokenize(_corpus(), False), 2)
    words = generate_text(model, 20000, False, seed=3).split()
    after_the = Counter(b for a, b in zip(words, words[1:]) if a == "the")
    assert after_the["cat"] / sum(after_the.values()) == pytest.approx(0.75, abs=0.03)


def test_a_context_that_only_runs_into_the_end_is_avoided():
    # 'x' is followed by 'y' (which loops back) or by 'z', which only leads to the corpus end
    tokens = "x y x y x z w".split()
    model = NgramModel.build(tokens, 2)
    assert not model.live[model.contexts.index(("z",))]
    out = generate_text(model, 500, False, seed=0)
    assert "z" not in out and "w" not in out and len(out.split()) == 500


def test_a_corpus_that_cannot_loop_restarts_on_new_lines():
    tokens = "a b c d e".split()
    out = generate_text(NgramModel.build(tokens, 3), 12, False, seed=2)
    assert len(out.split()) == 12 and "\n" in out
    for line in out.split("\n"):
        assert _ngrams(line.split(), 3) <= _ngrams(tokens, 3)


def _step_by_step(model, words, letters, seed):
    """The walk as it was first written: sample_next at every step, steered by the live
    contexts, words re-counted from the text (fine for a short text of a corpus that loops)."""
    rng = np.random.default_rng(seed)
    counts = np.array([c.sum() for c in model.counts])
    c = sample_next(np.arange(len(counts)), counts * model.live, rng)
    out = list(model.contexts[c])
    while len(("".join(out) if letters else " ".join(out)).split()) < words + letters:
        ok = model.live[model.successors[c]]
        k = sample_next(np.arange(len(ok)), model.counts[c] * ok if ok.any() else model.counts[c],
                        rng)
        out.append(model.symbols[c][k])
        c = int(model.successors[c][k])
    return ngram._first_words(out, words, letters)


@pytest.mark.parametrize("letters, order", [(False, 3), (True, 4)])
def test_same_text_as_step_by_step_sample_next(letters, order):
    model = NgramModel.build(tokenize(_corpus(), letters), order)
    for seed in (0, 1, 2):
        assert generate_text(model, 300, letters, seed) == _step_by_step(model, 300, letters, seed)


def test_twenty_thousand_letter_words_are_linear(monkeypatch):
    # the old loop re-joined the whole text at every letter: quadratic, minutes at this size.
    # Here each letter is one draw, and the text is joined once
    draws = []
    real = ngram._Walk.draw
    monkeypatch.setattr(ngram._Walk, "draw", lambda self, cum: draws.append(1) or real(self, cum))
    joins = []
    first_words = ngram._first_words
    monkeypatch.setattr(ngram, "_first_words", lambda *a: joins.append(1) or first_words(*a))
    out = generate_text(NgramModel.build(tokenize(_corpus(words=4000), True), 4), 20000, True)
    assert len(out.split()) == 20000
    assert len(joins) == 1 and len(draws) <= len(out) + 20  # + the start and the next word


@pytest.mark.parametrize("text, order", [("xxxxxxxxxx", 2), ("xxxxxxxxxx", 1), ("x", 1),
                                         ("abab", 2)])
def test_letters_that_never_reach_a_space_are_refused_at_once(text, order, monkeypatch):
    model = NgramModel.build(tokenize(text, True), order)
    draws = []
    real = ngram._Walk.draw
    monkeypatch.setattr(ngram._Walk, "draw", lambda self, cum: draws.append(1) or real(self, cum))
    with pytest.raises(UserError, match="has no space"):
        generate_text(model, 3, True)
    assert draws == []  # decided from the chain, before a letter is drawn


def test_a_letter_loop_without_a_space_is_avoided():
    # at order 3 'ha'/'ah' only lead to each other: endless, but no word ever ends there
    tokens = tokenize("ab cd ab hahahaha", True)
    model = NgramModel.build(tokens, 3)
    assert model.live[model.contexts.index(("h", "a"))]
    for seed in range(5):
        out = generate_text(model, 200, True, seed)
        assert len(out.split()) == 200 and "h" not in out


def test_letters_that_only_end_at_the_corpus_end_restart_on_new_lines():
    # the loop 'xy' holds no space; the only way out of it runs to the corpus end
    out = generate_text(NgramModel.build(tokenize("xyxyxy ab", True), 2), 50, True, seed=1)
    assert len(out.split()) == 50 and "\n" in out
    assert all(w in {"ab", "a", "b"} or set(w) <= {"x", "y"} or w.endswith("ab")
               for w in out.split())


def test_a_walk_that_falls_into_a_spaceless_loop_is_refused_where_it_falls():
    # every walk of 'ab xyxyxy' at order 2 ends in 'xyxy...'; one that starts at 'a' or 'b'
    # still gives a first word, so one word is refused only by the walks that cannot give it
    model = NgramModel.build(tokenize("ab xyxyxy", True), 2)
    given, refused = [], []
    for seed in range(40):
        try:
            given.append(generate_text(model, 1, True, seed))
        except UserError as exc:
            assert "loop without a space" in str(exc) and "0 of 1 words" in str(exc)
            refused.append(seed)
    assert given and set(given) <= {"ab", "b"} and refused
    with pytest.raises(UserError, match="after 1 of 2 words"):
        generate_text(model, 2, True, next(s for s in range(40) if s not in refused))


@pytest.mark.parametrize("text, order, words", [("one", 1, 7), ("one two", 2, 7),
                                                ("one two three", 3, 7)])
def test_word_corpora_of_one_word_or_the_order_itself_give_k_words(text, order, words):
    out = generate_text(NgramModel.build(tokenize(text, False), order), words, False, seed=4)
    assert len(out.split()) == words


def test_cli_prints_k_words(tmp_path):
    corpus = tmp_path / "c.txt"
    corpus.write_text(_corpus())
    res = run_cli("text", str(corpus), "--order", "3", "--words", "40", "--letters",
                  "--seed", "5")
    assert res.returncode == 0, res.stderr
    assert len(res.stdout.split()) == 40


@pytest.mark.parametrize("content, args, needle", [
    ("", ["--order", "2"], "empty"),
    ("   \n\t ", ["--order", "2"], "empty"),
    ("one two three", ["--order", "9"], "too few for order 9"),
    ("abc", ["--order", "9", "--letters"], "too few for order 9"),
    ("one", ["--order", "2"], "too few for order 2"),
    ("xxxxxxxxxx", ["--order", "2", "--letters"], "has no space"),
    ("ab xyxyxyxy", ["--order", "2", "--letters", "--seed", "1"], "loop without a space"),
    ("one two", ["--order", "0"], "out of range"),
    (b"\xff\xfe\x00bad", ["--order", "2"], "not UTF-8"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, content, args, needle):
    corpus = tmp_path / "c.txt"
    (corpus.write_bytes if isinstance(content, bytes) else corpus.write_text)(content)
    res = run_cli("text", str(corpus), "--words", "5", *args)
    assert res.returncode == 2
    assert needle in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert "Traceback" not in res.stderr


def test_missing_corpus(tmp_path):
    res = run_cli("text", str(tmp_path / "nope.txt"), "--order", "2", "--words", "5")
    assert res.returncode == 2 and "does not exist" in res.stderr
