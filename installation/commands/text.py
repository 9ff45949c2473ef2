"""``text``: Shannon's N-gram text from a corpus, on the textures' Markov sampling."""
from __future__ import annotations

import argparse

from installation.commands import HelpFormatter, number
from installation.commands.options import add_seed
from installation.errors import UserError
from installation.files import read_text
from installation.text import NgramModel, generate_text, tokenize

MAX_WORDS = 1_000_000


def run_text(args: argparse.Namespace) -> int:
    tokens = tokenize(read_text(args.corpus, "a UTF-8 text corpus"), args.letters)
    try:  # a corpus too short for its order, or letters that never reach a space
        model = NgramModel.build(tokens, args.order)
        text = generate_text(model, args.words, args.letters, args.seed)
    except UserError as exc:  # anything else is a bug and keeps its traceback
        raise UserError(f"{args.corpus}: {exc}") from None
    print(text)
    return 0


def register(sub) -> None:
    p = sub.add_parser("text", help="N-gram text (Shannon): letters or words sampled from a corpus",
                       formatter_class=HelpFormatter)
    p.add_argument("corpus", metavar="CORPUS", help="a UTF-8 text file")
    p.add_argument("--order", type=number(int, 1, 1000), required=True, metavar="N",
                   help="n-gram order: each symbol is drawn after the N-1 before it")
    p.add_argument("--words", type=number(int, 1, MAX_WORDS), required=True, metavar="K",
                   help="how many words to print")
    p.add_argument("--letters", action="store_true",
                   help="letter n-grams (drawn until K words are out) instead of word n-grams")
    add_seed(p, "random seed")
    p.set_defaults(handler=run_text)
