"""N-gram text (Shannon 1948): the video textures' Markov sampling over letters or words."""
from installation.text.ngram import NgramModel, generate_text, tokenize

__all__ = ["NgramModel", "generate_text", "tokenize"]
