"""The ROS 2 message types rvmon reads, registered from shipped ``.msg`` definitions.

``rosbags`` knows the standard ROS 2 types (std_msgs, geometry_msgs, nav_msgs)
but not Autoware's or vision_msgs'. Their definitions ship in ``msg/<package>/``
exactly as the packages define them (autoware_msgs, vision_msgs 4.x for ROS 2).
A recording that carries its own definition of a type (as MCAP and rosbag2
files do) is decoded with that one, so a newer or older package layout still
decodes field by field.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

MSG_DIR = Path(__file__).parent / "msg"


def shipped_definitions() -> dict[str, str]:
    """``package/msg/Name`` -> the text of its shipped ``.msg`` file."""
    return {f"{path.parent.name}/msg/{path.stem}": path.read_text(encoding="utf-8") for path in sorted(MSG_DIR.glob("*/*.msg"))}


def build_typestore(recorded: Mapping[str, tuple[str, str]] | None = None) -> Typestore:
    """A ROS 2 Humble typestore plus the shipped types. ``recorded`` maps a type name to
    ``(format, definition)`` as a recording carries it; for types that are not standard
    ROS 2 ones it wins over the shipped definition."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict = {}
    for name, (fmt, text) in (recorded or {}).items():
        if fmt == "msg" and text.strip():
            try:
                types.update(_parse_bundle(name, text))
            except Exception:  # a definition rosbags cannot parse: fall back to the shipped one, if any
                continue
    for name, text in shipped_definitions().items():
        if name not in types:
            types.update(get_types_from_msg(text, name))
    store.register({name: fields for name, fields in types.items() if name not in store.fielddefs})
    return store


def _parse_bundle(name: str, text: str) -> dict:
    """A recorded ``ros2msg`` definition: the type itself, then ``MSG: pkg/Type`` sections."""
    types: dict = {}
    sections = text.split("\n" + "=" * 80 + "\n")
    types.update(get_types_from_msg(sections[0], name))
    for section in sections[1:]:
        head, _, body = section.partition("\n")
        sub = head.removeprefix("MSG: ").strip()
        if "/" in sub and "/msg/" not in sub:
            sub = sub.replace("/", "/msg/", 1)
        types.update(get_types_from_msg(body, sub))
    return types
