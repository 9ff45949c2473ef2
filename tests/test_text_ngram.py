"""N-gram text: only seen n-grams, counts followed, dead ends avoided or restarted, bad input."""
from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from helpers import run_cli
from installation.text import NgramModel, generate_text, tokenize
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
