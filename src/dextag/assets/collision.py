"""Collision bit masks shared by every model in the scene.

MuJoCo makes a contact when `(contype1 & conaffinity2) or (contype2 & conaffinity1)`; it also skips every
parent-child body pair and pairs of two static bodies. The groups below reproduce the official WUJI filter
(robot-facts §1.7: palm, link3, link4 collide with each other; link2 only with other link2; link1 nothing)
and add the environment:

| group       | contype | collides with                         |
|-------------|---------|---------------------------------------|
| table       | 1       | object, arm, hand                     |
| object      | 2       | table, arm, hand                      |
| arm         | 4       | table, object (no arm self-collision) |
| hand        | 8       | table, object, hand                   |
| hand link2  | 16      | table, object, other link2            |
"""

from __future__ import annotations

TABLE, OBJECT, ARM, HAND, HAND_LINK2 = 1, 2, 4, 8, 16

MASKS: dict[str, tuple[int, int]] = {  # group -> (contype, conaffinity)
    "table": (TABLE, OBJECT | ARM | HAND | HAND_LINK2),
    "object": (OBJECT, TABLE | ARM | HAND | HAND_LINK2),
    "arm": (ARM, TABLE | OBJECT),
    "hand": (HAND, TABLE | OBJECT | HAND),
    "hand_link2": (HAND_LINK2, TABLE | OBJECT | HAND_LINK2),
    "visual": (0, 0),
}


def set_group(geom, group: str) -> None:
    """Set `contype`/`conaffinity` of an `mjsGeom` from a group name of `MASKS`."""
    geom.contype, geom.conaffinity = MASKS[group]
