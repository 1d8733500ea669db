"""C data layouts: struct types with scalar and fixed-array fields, written out as C
typedefs and designated initialisers, and the same layouts as ctypes structures.

A value of a ``Struct`` is a dict of its field names; an array field's value is a list
of at most its dimension's size (the rest of the array is zero, as C initialises it).
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Scalar:
    c: str              # the C spelling of the type


REAL = Scalar("real_t")
INT32 = Scalar("int32_t")
UINT32 = Scalar("uint32_t")      # a bitmask
BOOL = Scalar("bool")
TEXT = Scalar("const char *")


@dataclass(frozen=True)
class Dim:
    """An array's size, as a macro of the header."""
    macro: str
    size: int


@dataclass(frozen=True)
class Field:
    name: str
    type: Scalar | Struct
    dim: Dim | None = None
    doc: str = ""


@dataclass(frozen=True)
class Struct:
    name: str
    fields: tuple[Field, ...]
    doc: str = ""


def _structs(t: Struct, seen: dict[str, Struct]) -> None:
    for f in t.fields:
        if isinstance(f.type, Struct):
            _structs(f.type, seen)
    if t.name in seen:
        assert seen[t.name] == t, f"two layouts named {t.name}"
    seen[t.name] = t


def _dims(t: Struct, seen: dict[str, Dim]) -> None:
    for f in t.fields:
        if f.dim is not None:
            assert seen.setdefault(f.dim.macro, f.dim) == f.dim, f"two sizes named {f.dim.macro}"
        if isinstance(f.type, Struct):
            _dims(f.type, seen)


def declarations(root: Struct) -> str:
    """The size macros and typedefs of ``root`` and every struct it holds, inner first."""
    dims: dict[str, Dim] = {}
    _dims(root, dims)
    structs: dict[str, Struct] = {}
    _structs(root, structs)
    out = [f"#define {d.macro} {d.size}" for d in dims.values()]
    for t in structs.values():
        out.append("")
        if t.doc:
            out.append(f"/* {t.doc} */")
        out.append("typedef struct {")
        for f in t.fields:
            decl = f"{f.type.c if isinstance(f.type, Scalar) else f.type.name} {f.name}"
            decl = decl.replace("* ", "*")
            if f.dim is not None:
                decl += f"[{f.dim.macro}]"
            out.append(f"    {decl};" + (f"    /* {f.doc} */" if f.doc else ""))
        out.append(f"}} {t.name};")
    return "\n".join(out) + "\n"


def _literal(t: Scalar, v) -> str:
    if t is REAL:
        x = float(v)
        assert math.isfinite(x), x
        return f"REAL_C({x!r})"          # repr: the shortest decimal that reads back exactly
    if t is INT32:
        assert isinstance(v, int) and not isinstance(v, bool) and -2**31 <= v < 2**31, v
        return str(v)
    if t is UINT32:
        assert isinstance(v, int) and 0 <= v < 2**32, v
        return f"0x{v:X}u"
    if t is BOOL:
        return "true" if v else "false"
    assert isinstance(v, str) and v.isascii() and v.isprintable(), v
    return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _wrap(items: list[str], indent: str, width: int = 96) -> list[str]:
    lines, line = [], ""
    for item in items:
        if line and len(indent) + len(line) + len(item) + 2 > width:
            lines.append(indent + line.rstrip())
            line = ""
        line += item + ", "
    if line:
        lines.append(indent + line.rstrip())
    return lines


def initializer(t: Struct, value: dict, indent: str = "") -> list[str]:
    """The lines of ``{ .field = ..., }`` for ``value`` of layout ``t``."""
    assert set(value) == {f.name for f in t.fields}, (t.name, set(value) ^ {f.name for f in t.fields})
    inner = indent + "    "
    out = ["{"]
    for f in t.fields:
        v = value[f.name]
        if f.dim is None and isinstance(f.type, Scalar):
            out.append(f"{inner}.{f.name} = {_literal(f.type, v)},")
        elif f.dim is None:
            body = initializer(f.type, v, inner)
            out += [f"{inner}.{f.name} = {body[0]}", *body[1:-1], body[-1] + ","]
        else:
            assert len(v) <= f.dim.size, (f.name, len(v), f.dim)
            if isinstance(f.type, Scalar):
                items = [_literal(f.type, x) for x in v]
                one = f"{inner}.{f.name} = {{{', '.join(items)}}},"
                if len(one) <= 96:
                    out.append(one)
                else:
                    out += [f"{inner}.{f.name} = {{", *_wrap(items, inner + "    "), f"{inner}}},"]
            else:
                out.append(f"{inner}.{f.name} = {{")
                for x in v:
                    body = initializer(f.type, x, inner + "    ")
                    out += [inner + "    " + body[0], *body[1:-1], body[-1] + ","]
                out.append(f"{inner}}},")
    out.append(indent + "}")
    return out


_CTYPES = {"int32_t": ctypes.c_int32, "uint32_t": ctypes.c_uint32, "bool": ctypes.c_bool,
           "const char *": ctypes.c_char_p}


def ctypes_type(t: Struct, real, _made: dict | None = None):
    """``t`` as a ctypes.Structure class, real_t being ``real`` (c_double or c_float)."""
    made = {} if _made is None else _made
    if t.name in made:
        return made[t.name]
    fields = []
    for f in t.fields:
        if isinstance(f.type, Struct):
            ct = ctypes_type(f.type, real, made)
        else:
            ct = real if f.type is REAL else _CTYPES[f.type.c]
        fields.append((f.name, ct * f.dim.size if f.dim else ct))
    made[t.name] = type(t.name, (ctypes.Structure,), {"_fields_": fields})
    return made[t.name]
