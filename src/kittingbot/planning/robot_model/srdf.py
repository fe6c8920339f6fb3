"""SRDF reading: the link pairs MoveIt never checks for self-collision (``disable_collisions``)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from kittingbot.core.errors import InputError


def read_disabled_pairs(path: Path) -> list[tuple[str, str]]:
    """The (link1, link2) names of every ``<disable_collisions>`` of an SRDF file; InputError
    naming the file when it cannot be read or an entry lacks a link."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise InputError(f"{path}: cannot read SRDF ({e})") from e
    out = []
    for k, el in enumerate(root.iter("disable_collisions")):
        a, b = el.get("link1"), el.get("link2")
        if not a or not b:
            raise InputError(f"{path}: <disable_collisions> number {k + 1} lacks link1 or link2")
        out.append((a, b))
    return out


def read_chain(path: Path, group: str) -> tuple[str, str] | None:
    """(base_link, tip_link) of the ``<chain>`` of planning group ``group`` in an SRDF file (a
    group of sub-groups is searched through them), or None if it has none."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise InputError(f"{path}: cannot read SRDF ({e})") from e
    groups = {g.get("name", ""): g for g in root.findall("group")}
    todo, seen = [group], set()
    while todo:
        g = groups.get(todo.pop(0))
        if g is None or g.get("name") in seen:
            continue
        seen.add(g.get("name", ""))
        ch = g.find("chain")
        if ch is not None and ch.get("base_link") and ch.get("tip_link"):
            return ch.get("base_link", ""), ch.get("tip_link", "")
        todo += [s.get("name", "") for s in g.findall("group")]
    return None
