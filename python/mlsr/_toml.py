"""A problem given as a Python dict, written as the TOML text the parser validates.

Only the value types a problem file uses: tables (dict), arrays of tables (list of dict),
arrays (list, tuple, numpy arrays), strings, booleans, integers and floats (numpy scalars
too). Anything else is refused with the key that holds it.
"""

import math
import re

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


class DictError(ValueError):
    """A value of the dict that no problem file could hold (re-raised as InputError)."""


def _key(k, path):
    if not isinstance(k, str):
        raise DictError(f"{_path(path)}: keys must be strings, got {k!r} ({type(k).__name__})")
    if _BARE.match(k):
        return k
    return '"' + k.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _path(path):
    return ".".join(path) if path else "<top level>"


def _plain(value):
    """numpy arrays and scalars as plain Python values (no numpy import needed)."""
    tolist = getattr(value, "tolist", None)
    if tolist is not None and not isinstance(value, (str, bytes)):
        return tolist()
    return value


def _value(v, path):
    v = _plain(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x, path + [f"[{i}]"]) for i, x in enumerate(v)) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k, path)} = {_value(x, path + [k])}" for k, x in v.items()) + " }"
    raise DictError(f"{_path(path)}: a value of type {type(v).__name__} ({v!r}) cannot be part of a problem; "
                    "use numbers, strings, booleans, lists or dicts")


def _is_table_array(v):
    v = _plain(v)
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def _table(d, path, out):
    if not isinstance(d, dict):
        raise DictError(f"{_path(path)}: expected a dict (a table), got {type(d).__name__}")
    tables, arrays = [], []
    for k, v in d.items():
        _key(k, path)
        if isinstance(v, dict):
            tables.append((k, v))
        elif _is_table_array(v):
            arrays.append((k, v))
        else:
            out.append(f"{_key(k, path)} = {_value(v, path + [k])}")
    for k, v in tables:
        name = ".".join(_key(p, path) for p in path + [k])
        out.append(f"\n[{name}]")
        _table(v, path + [k], out)
    for k, v in arrays:
        name = ".".join(_key(p, path) for p in path + [k])
        for i, element in enumerate(_plain(v)):
            out.append(f"\n[[{name}]]")
            # Inside an array of tables, nested tables are written inline.
            for ek, ev in element.items():
                out.append(f"{_key(ek, path + [k])} = {_value(ev, path + [k, f'[{i}]', ek])}")


def dict_to_toml(d):
    """The TOML text of a problem dict (raises DictError naming the key of a bad value)."""
    out = []
    _table(d, [], out)
    return "\n".join(out) + "\n"
