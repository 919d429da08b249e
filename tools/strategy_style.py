"""One colour and line style per strategy, used by every figure of tools/.

A strategy keeps its colour in every figure; the variants of one
(`horizon:connect_weight=30`, a sweep's `comm_aware@KEY=VALUE`) share their
strategy's colour and are told apart by line style. The colours are Okabe and
Ito's (2008) colour-blind-safe palette; the two blues are not both used for
strategies (comm_aware is the dark one, horizon vermillion).
"""

import re
import zlib

# The shipped strategies (common/src/planner.cpp's registry), in the order
# figures list them.
STRATEGY_COLOURS = {
    "comm_aware": "#0072B2",    # blue
    "sensing_only": "#E69F00",  # orange
    "comm_only": "#009E73",     # bluish green
    "lawnmower": "#CC79A7",     # reddish purple
    "random": "#555555",        # grey
    "horizon": "#D55E00",       # vermillion
}
STRATEGY_LINESTYLES = {"comm_aware": "-", "sensing_only": "--", "comm_only": "-.", "lawnmower": ":",
                       "random": "-", "horizon": "-"}
# A strategy of no entry above (a new planner): a colour chosen by its name,
# so that it too keeps it from figure to figure.
SPARE_COLOURS = ["#56B4E9", "#F0E442", "#000000", "#882255", "#117733"]
VARIANT_LINESTYLES = ["-", "--", ":", "-.", (0, (5, 1, 1, 1)), (0, (1, 3))]


def strategy_of(label):
    """The planner of a label: 'horizon:connect_weight=30' and 'horizon@x=1' -> 'horizon'."""
    return re.split(r"[:@]", label, maxsplit=1)[0]


def colour(label):
    name = strategy_of(label)
    if name in STRATEGY_COLOURS:
        return STRATEGY_COLOURS[name]
    return SPARE_COLOURS[zlib.crc32(name.encode("utf-8")) % len(SPARE_COLOURS)]


def order_key(label):
    """Sort key: the shipped strategies in their order, then by name."""
    name = strategy_of(label)
    known = list(STRATEGY_COLOURS)
    return (known.index(name) if name in known else len(known), name, label)


def styles(labels):
    """{label: (colour, linestyle)}: a label alone of its strategy gets the
    strategy's line style, several variants of one strategy a style each."""
    out, seen = {}, {}
    for label in labels:
        name = strategy_of(label)
        i = seen.get(name, 0)
        seen[name] = i + 1
        same = [x for x in labels if strategy_of(x) == name]
        ls = STRATEGY_LINESTYLES.get(name, "-") if len(same) == 1 else VARIANT_LINESTYLES[i % len(VARIANT_LINESTYLES)]
        out[label] = (colour(label), ls)
    return out
