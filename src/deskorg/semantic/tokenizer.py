"""BERT's uncased WordPiece tokeniser in plain Python, as the MiniLM model's ``tokenizer.json`` configures it.

It reproduces the Hugging Face fast tokeniser (``BertNormalizer`` with lowercasing and accent stripping,
``BertPreTokenizer``, greedy longest-match WordPiece with ``##`` continuations, ``[CLS] ... [SEP]``), so the
ids it returns are the ones the weights were trained on; ``tests/semantic`` checks them on tricky strings.
"""

from __future__ import annotations

import re
import unicodedata
from functools import lru_cache
from pathlib import Path

__all__ = ["WordPieceTokenizer"]


def _is_control(ch: str) -> bool:
    if ch in "\t\n\r":
        return False
    return unicodedata.category(ch).startswith("C")


def _is_punctuation(ch: str) -> bool:
    cp = ord(ch)
    # every printable ASCII non-alphanumeric counts (as in BERT), e.g. $ + < = > ^ ` | ~
    if 33 <= cp <= 47 or 58 <= cp <= 64 or 91 <= cp <= 96 or 123 <= cp <= 126:
        return True
    return unicodedata.category(ch).startswith("P")


def _is_cjk(cp: int) -> bool:
    return (0x4E00 <= cp <= 0x9FFF or 0x3400 <= cp <= 0x4DBF or 0x20000 <= cp <= 0x2A6DF or 0x2A700 <= cp <= 0x2B73F
            or 0x2B740 <= cp <= 0x2B81F or 0x2B820 <= cp <= 0x2CEAF or 0xF900 <= cp <= 0xFAFF
            or 0x2F800 <= cp <= 0x2FA1F)


#: ASCII as :meth:`WordPieceTokenizer.normalize` treats it: control characters dropped, tab/newline/return
#: a space (the rest of ASCII is left as it is, then lowercased)
_ASCII_CLEAN = {**{c: None for c in (*range(0, 9), 11, 12, *range(14, 32), 127)}, 9: " ", 10: " ", 13: " "}
#: ASCII as :meth:`WordPieceTokenizer.pre_tokenize` splits it: runs of letters and digits, and each other
#: printable character (every one is punctuation to BERT) a word of its own
_ASCII_WORD = re.compile(r"[a-z0-9]+|[!-/:-@\[-`{-~]")


def _ascii_words(text: str) -> list[str]:
    """``pre_tokenize(normalize(text))`` for an ASCII ``text``, by one translate and one regex instead of a
    Python loop per character (tokenising was a tenth of an uncached scenario's time)."""
    return _ASCII_WORD.findall(text.translate(_ASCII_CLEAN).lower())


class WordPieceTokenizer:
    """Text -> token ids for an uncased BERT vocabulary (one token per line of ``vocab.txt``)."""

    def __init__(self, vocab: dict[str, int], *, max_length: int = 256, max_chars_per_word: int = 100,
                 specials: tuple[str, str, str, str] = ("[CLS]", "[SEP]", "[UNK]", "[PAD]")):
        self.vocab = vocab
        self.max_length = max_length
        self.max_chars_per_word = max_chars_per_word
        # (first, last, unknown, padding) tokens: BERT's by default; MPNet's vocabulary is BERT's with
        # RoBERTa's <s> ... </s> around each text and <pad> (tokenizer.json's post-processor)
        cls, sep, unk, pad = specials
        self.cls_id, self.sep_id = vocab[cls], vocab[sep]
        self.unk_id, self.pad_id = vocab[unk], vocab[pad]
        self._word_ids = lru_cache(maxsize=65536)(self._word_ids_uncached)

    @classmethod
    def from_file(cls, path: str | Path, **kwargs) -> WordPieceTokenizer:
        """Read ``vocab.txt`` (the token on line i has id i)."""
        lines = Path(path).read_text(encoding="utf-8").split("\n")
        if lines and lines[-1] == "":
            lines.pop()
        return cls({tok: i for i, tok in enumerate(lines)}, **kwargs)

    @staticmethod
    def normalize(text: str) -> str:
        """Clean control characters, space out CJK ideographs, strip accents, lowercase (BertNormalizer)."""
        out = []
        for ch in text:
            cp = ord(ch)
            if cp == 0 or cp == 0xFFFD or _is_control(ch):
                continue
            if ch.isspace():
                out.append(" ")
            elif _is_cjk(cp):
                out.append(f" {ch} ")
            else:
                out.append(ch)
        text = unicodedata.normalize("NFD", "".join(out))
        text = "".join(ch for ch in text if unicodedata.category(ch) != "Mn")
        return text.lower()

    @staticmethod
    def pre_tokenize(text: str) -> list[str]:
        """Split on whitespace, and every punctuation character into a word of its own (BertPreTokenizer)."""
        words, current = [], []
        for ch in text:
            if ch.isspace():
                if current:
                    words.append("".join(current))
                    current = []
            elif _is_punctuation(ch):
                if current:
                    words.append("".join(current))
                    current = []
                words.append(ch)
            else:
                current.append(ch)
        if current:
            words.append("".join(current))
        return words

    def _word_ids_uncached(self, word: str) -> tuple[int, ...]:
        if len(word) > self.max_chars_per_word:
            return (self.unk_id,)
        ids, start = [], 0
        while start < len(word):
            end = len(word)
            while end > start:
                piece = word[start:end] if start == 0 else "##" + word[start:end]
                if piece in self.vocab:
                    ids.append(self.vocab[piece])
                    break
                end -= 1
            else:  # no piece matches: the whole word is unknown
                return (self.unk_id,)
            start = end
        return tuple(ids)

    def tokenize_ids(self, text: str) -> list[int]:
        """The ids of ``text`` without special tokens or truncation."""
        words = _ascii_words(text) if text.isascii() else self.pre_tokenize(self.normalize(text))
        ids: list[int] = []
        for word in words:
            ids.extend(self._word_ids(word))
        return ids

    def encode(self, text: str) -> list[int]:
        """``[CLS] ids [SEP]`` (the ``specials``' first two), the ids truncated so the whole fits ``max_length``."""
        ids = self.tokenize_ids(text)[: self.max_length - 2]
        return [self.cls_id, *ids, self.sep_id]
