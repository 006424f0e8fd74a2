"""deskorg.core.reading.hidden_characters: the one definition of what an id or a name must not hold."""

import pytest

from deskorg.core.reading import control_character, hidden_characters


@pytest.mark.parametrize("ch", ["\x00", "\x1b", "\x7f", "\x9b", "\u202e", "\u200b", "\ufeff", "\u2066",
                                "\ud800", "\ufffd"])
def test_controls_formatting_surrogates_and_the_replacement_mark_are_hidden(ch):
    assert hidden_characters(f"a{ch}b") == [ch]
    assert hidden_characters(f"a{ch}b", whitespace=False) == [ch]
    assert control_character(f"a{ch}b") == f"U+{ord(ch):04X}"


@pytest.mark.parametrize("ch", ["\t", "\n", "\r"])
def test_whitespace_counts_only_when_asked(ch):
    assert hidden_characters(f"a{ch}b") == [] and control_character(f"a{ch}b") is None
    assert hidden_characters(f"a{ch}b", whitespace=False) == [ch]


@pytest.mark.parametrize("ch", ["\x85", "\u2028", "\u2029", "\x0b", "\x0c", "\x1c", "\x1f"])
def test_line_breaks_only_some_tools_see_always_count(ch):
    # Python calls them whitespace, but an id holding one is one line in JSON or CSV and two in an editor
    assert ch.isspace()
    assert hidden_characters(f"a{ch}b") == [ch] and control_character(f"a{ch}b") == f"U+{ord(ch):04X}"
    assert hidden_characters(f"a{ch}b", whitespace=False) == [ch]


@pytest.mark.parametrize("text", ["my cup", "café", "書類", "🙂 mug", "NBSP\u00a0ok", ""])
def test_plain_text_has_none(text):
    assert hidden_characters(text, whitespace=False) == [] and control_character(text) is None


def test_each_once_in_order_of_first_appearance():
    assert hidden_characters("\u202ex\x00y\u202e\x00") == ["\u202e", "\x00"]
    assert control_character("x\u200by\x00") == "U+200B"


@pytest.mark.parametrize("text, value", [("12", 12), ("-3", -3), ("0", 0), ("\u0661", None), ("\u00b2", None),
                                         ("--3", None), ("3-", None), ("-", None), ("", None), (" 3", None),
                                         ("1_0", None)])
def test_plain_int_reads_ascii_digits_only(text, value):
    from deskorg.core.reading import plain_int

    assert plain_int(text) == value
