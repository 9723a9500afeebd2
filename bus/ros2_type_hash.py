"""RIHS01 type hashes of the ROS 2 messages the driver speaks (REP 2016, rosidl's type description interface).

rmw_zenoh puts each type's hash in every topic key and liveliness token (bus/rmw_zenoh.py), so a subscriber
matches only a publisher of the same type definition. The hash is computed here, without ROS 2, from the
``.msg`` definitions of bus/ros2_messages.py (``DEFINITIONS``):

1. a type's description is its full name (``geometry_msgs/msg/Twist``) and its fields in order, each with a
   name and a field type: ``type_id`` (the FieldType constants of type_description_interfaces: 1 nested,
   11 float64, 17 string, ...; +48 for a fixed array, +96 for a bounded and +144 for an unbounded
   sequence), ``capacity`` (the array's size or the sequence's bound, else 0), ``string_capacity`` (a
   bounded string's bound, else 0) and ``nested_type_name`` (a nested type's full name, else empty);
   default values are not hashed;
2. the hashed document is ``{"type_description": <the type's>, "referenced_type_descriptions": [<every type
   it uses, directly or not, once each, sorted by name>]}``, written as JSON with the keys in that order and
   the separators ``", "`` and ``": "``;
3. the hash is ``RIHS01_`` and the SHA-256 of that text in hex.

Checked against implementations we did not write: rmw_zenoh's documented example keys (std_msgs/String) and
the ``rosbags`` package's ``hash_rihs01`` (tests/test_rmw_zenoh.py).
"""

from __future__ import annotations

import hashlib
import json
from functools import lru_cache

from bus.ros2_messages import DEFINITIONS

NESTED_TYPE_ID = 1
PRIMITIVE_TYPE_IDS = {"int8": 2, "uint8": 3, "int16": 4, "uint16": 5, "int32": 6, "uint32": 7, "int64": 8,
                      "uint64": 9, "float32": 10, "float64": 11, "char": 13, "bool": 15, "byte": 16, "string": 17}
"""type_description_interfaces/msg/FieldType's constants for the primitive types a ``.msg`` names."""
FIXED_ARRAY_OFFSET = 48
"""type_id + this: a fixed-size array of that type (``float64[36]``)."""
RIHS01_PREFIX = "RIHS01_"


def _full_name(package: str, type_name: str) -> str:
    """``Vector3`` in geometry_msgs -> ``geometry_msgs/msg/Vector3``; ``std_msgs/Header`` -> ``std_msgs/msg/Header``."""
    owner, _, name = type_name.rpartition("/")
    return f"{owner or package}/msg/{name}"


def _short(type_name: str) -> str:
    return type_name.replace("/msg/", "/")


def _field(package: str, line: str) -> dict:
    type_text, name = line.split()
    capacity, offset = 0, 0
    if type_text.endswith("]"):
        type_text, _, size = type_text[:-1].partition("[")
        if not size.isdigit():
            raise ValueError(f"{line!r}: only fixed-size arrays are described here")
        capacity, offset = int(size), FIXED_ARRAY_OFFSET
    if type_text in PRIMITIVE_TYPE_IDS:
        type_id, nested = PRIMITIVE_TYPE_IDS[type_text], ""
    else:
        type_id, nested = NESTED_TYPE_ID, _full_name(package, type_text)
    return {"name": name, "type": {"type_id": type_id + offset, "capacity": capacity, "string_capacity": 0,
                                   "nested_type_name": nested}}


def individual_description(type_name: str) -> dict:
    """``{"type_name", "fields"}`` of one type (``package/msg/Name``), from its ``.msg`` definition."""
    package = type_name.split("/")[0]
    try:
        text = DEFINITIONS[_short(type_name)]
    except KeyError:
        raise ValueError(f"{type_name}: not one of the described types ({', '.join(sorted(DEFINITIONS))})") from None
    return {"type_name": type_name, "fields": [_field(package, line) for line in text.splitlines()]}


def referenced_types(type_name: str) -> list[str]:
    """Every type ``type_name`` uses, directly or through another, once each, sorted by name."""
    seen: set[str] = set()
    pending = [type_name]
    while pending:
        for field in individual_description(pending.pop())["fields"]:
            nested = field["type"]["nested_type_name"]
            if nested and nested not in seen:
                seen.add(nested)
                pending.append(nested)
    return sorted(seen)


def type_description(type_name: str) -> dict:
    """The hashed document of REP 2016: the type's description and those of every type it references."""
    return {"type_description": individual_description(type_name),
            "referenced_type_descriptions": [individual_description(name) for name in referenced_types(type_name)]}


@lru_cache(maxsize=None)
def rihs01(type_name: str) -> str:
    """``RIHS01_<sha256 hex>`` of ``type_name`` (``geometry_msgs/msg/Twist``)."""
    text = json.dumps(type_description(type_name), separators=(", ", ": "), ensure_ascii=True, allow_nan=False)
    return RIHS01_PREFIX + hashlib.sha256(text.encode()).hexdigest()
