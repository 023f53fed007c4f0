"""The DAVIS 2017 video lists the Distracting Control Suite draws backgrounds from.

The lists are the official DAVIS-2017 train (60) and validation (30) splits, in the suite's order: a difficulty that
uses N videos takes the first N of its split's list (see ``dcs-reference.md`` section 2.4).
"""

from __future__ import annotations

from collections.abc import Sequence

TRAIN_VIDEOS: tuple[str, ...] = (
    "bear",
    "bmx-bumps",
    "boat",
    "boxing-fisheye",
    "breakdance-flare",
    "bus",
    "car-turn",
    "cat-girl",
    "classic-car",
    "color-run",
    "crossing",
    "dance-jump",
    "dancing",
    "disc-jockey",
    "dog-agility",
    "dog-gooses",
    "dogs-scale",
    "drift-turn",
    "drone",
    "elephant",
    "flamingo",
    "hike",
    "hockey",
    "horsejump-low",
    "kid-football",
    "kite-walk",
    "koala",
    "lady-running",
    "lindy-hop",
    "longboard",
    "lucia",
    "mallard-fly",
    "mallard-water",
    "miami-surf",
    "motocross-bumps",
    "motorbike",
    "night-race",
    "paragliding",
    "planes-water",
    "rallye",
    "rhino",
    "rollerblade",
    "schoolgirls",
    "scooter-board",
    "scooter-gray",
    "sheep",
    "skate-park",
    "snowboard",
    "soccerball",
    "stroller",
    "stunt",
    "surf",
    "swing",
    "tennis",
    "tractor-sand",
    "train",
    "tuk-tuk",
    "upside-down",
    "varanus-cage",
    "walking",
)

VALIDATION_VIDEOS: tuple[str, ...] = (
    "bike-packing",
    "blackswan",
    "bmx-trees",
    "breakdance",
    "camel",
    "car-roundabout",
    "car-shadow",
    "cows",
    "dance-twirl",
    "dog",
    "dogs-jump",
    "drift-chicane",
    "drift-straight",
    "goat",
    "gold-fish",
    "horsejump-high",
    "india",
    "judo",
    "kite-surf",
    "lab-coat",
    "libby",
    "loading",
    "mbike-trick",
    "motocross-jump",
    "paragliding-launch",
    "parkour",
    "pigs",
    "scooter-black",
    "shooting",
    "soapbox",
)

#: Split names accepted by ``split=`` (aliases map to the canonical names "train" and "validation").
SPLIT_ALIASES: dict[str, str] = {"train": "train", "training": "train", "validation": "validation", "val": "validation"}

DAVIS_SPLITS: dict[str, tuple[str, ...]] = {"train": TRAIN_VIDEOS, "validation": VALIDATION_VIDEOS}


def canonical_split(split: str) -> str:
    """Map a split name or alias to ``"train"`` or ``"validation"``."""
    try:
        return SPLIT_ALIASES[split]
    except (KeyError, TypeError):
        raise ValueError(f"Unknown split {split!r}; expected one of {', '.join(SPLIT_ALIASES)}.") from None


def select_videos(names: Sequence[str], count: int | None) -> list[str]:
    """The first ``count`` names of a split's list (all of them for ``None``), as the suite selects them."""
    if count is None:
        return list(names)
    if not isinstance(count, int) or isinstance(count, bool) or not 1 <= count <= len(names):
        raise ValueError(f"background_videos count must be an int in [1, {len(names)}], got {count!r}.")
    return list(names[:count])
