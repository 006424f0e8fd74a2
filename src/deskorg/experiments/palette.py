"""One colour per model, the same in every figure deskorg draws (reports, power plots, pictures).

:func:`model_colour` gives the registered models fixed colours (the baseline
``random`` grey) and any other name a colour derived from the name alone, so a
model keeps its colour whichever models share a figure and in whatever order.
"""

from __future__ import annotations

import zlib

#: the registered models' colours (colour-blind-safe Okabe-Ito hues; the baseline grey)
MODEL_COLOURS = {"forest": "#0072B2", "forest-anyk": "#56B4E9", "mln": "#D55E00", "random": "#7F7F7F"}
#: colours for other model names, picked by a checksum of the name
EXTRA_COLOURS = ("#009E73", "#CC79A7", "#E69F00", "#882255", "#117733", "#332288", "#999933", "#AA4499")


def model_colour(name: str) -> str:
    """The colour (``#rrggbb``) ``name`` is drawn in in every figure."""
    if name in MODEL_COLOURS:
        return MODEL_COLOURS[name]
    return EXTRA_COLOURS[zlib.crc32(name.encode("utf-8")) % len(EXTRA_COLOURS)]
