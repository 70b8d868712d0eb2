"""Message declarations, and everything that comes from them.

Each message of the protocol is declared once, in ``antnav/protocol.py``, as a dataclass whose
fields are annotated with their wire type and a :func:`wire` spec (constraints, required or
optional on the wire, a one-line meaning). From that declaration come:

- decoding and validation: a msgspec Struct per message (``v`` first and required, exactly
  the integer 1), decoded at C speed, then the dataclass the processes use;
- encoding (:meth:`to_wire`): the map of the declared fields, optional ones left out at their
  default;
- the field tables of docs/PROTOCOL.md (``python -m antnav.schema markdown --write
  docs/PROTOCOL.md``; a test fails when the page and the declarations differ);
- the JSON schemas of the recorded channels (antnav/viewer/schemas.py).

The constructor's defaults are the code's convenience; whether a field may be left out *on
the wire* is the spec's ``optional`` alone (an Act's ``retrace`` defaults to 0 in Python but
a peer must send it).

    python -m antnav.schema markdown [--write FILE | --check FILE]
    python -m antnav.schema json [NAME]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
import types
import typing
from collections.abc import Callable, Iterable
from typing import Annotated, Any, Literal

import msgspec
from msgspec.structs import astuple

# A finite float, as a range msgspec checks in C: NaN fails both bounds, ±inf one of them.
FLOAT_MAX = sys.float_info.max
_FINITE_BOUNDS = (repr(-FLOAT_MAX), repr(FLOAT_MAX))


def wire(meaning: str, *, optional: bool = False, since: str | None = None,
         name: str | None = None, finite: bool = False, unique: bool = False,
         encode: Callable[[Any], Any] | None = None, **constraints: Any) -> msgspec.Meta:
    """One field's spec, for ``Annotated[type, wire(...)]``.

    ``meaning`` is the line docs/PROTOCOL.md shows; ``optional`` lets a peer leave the field
    out (it then takes the dataclass default); ``since`` the protocol revision that added
    it; ``name`` its key on the wire when that is not the attribute's name; ``finite`` refuses
    NaN and infinities; ``unique`` a list with an item twice; ``encode`` turns the attribute
    into what is sent; ``constraints`` are msgspec's (``ge``, ``le``, ``max_length``, ...).
    """
    if finite:
        constraints.update(ge=-FLOAT_MAX, le=FLOAT_MAX)
    extra = {"optional": optional, "since": since, "name": name, "finite": finite,
             "unique": unique, "encode": encode}
    return msgspec.Meta(description=meaning, extra=extra, **constraints)


def finite(meaning: str | None = None) -> Any:
    """``Annotated[float, finite()]``: a finite number (an integer is taken as a float)."""
    return msgspec.Meta(ge=-FLOAT_MAX, le=FLOAT_MAX, description=meaning,
                        extra={"finite": True})


# ---------------------------------------------------------------------------
# Reading a declaration


@dataclasses.dataclass(frozen=True)
class FieldSpec:
    attr: str  # the dataclass attribute
    key: str  # its key on the wire
    type: Any  # the annotation without its spec (constraints of items stay inside)
    meta: msgspec.Meta | None  # the field's own constraints and spec
    optional: bool
    default: Any  # the dataclass default (dataclasses.MISSING if none)

    @property
    def extra(self) -> dict:
        return (self.meta.extra or {}) if self.meta is not None else {}


@dataclasses.dataclass
class MessageSpec:
    """What :func:`declare` learned from a message's dataclass."""

    cls: type
    name: str
    versioned: bool
    fields: list[FieldSpec]
    version: int = 1
    wire_type: Any = None  # the msgspec Struct decoded
    decoder: Any = None
    convert: Any = None  # wire Struct -> dataclass
    encode: Any = None  # dataclass -> wire map


def _is_spec(meta: Any) -> bool:
    return isinstance(meta, msgspec.Meta) and "optional" in (meta.extra or {})


def _split(annotation: Any) -> tuple[Any, msgspec.Meta | None]:
    """(the type with any other constraints, the field's own spec) of
    ``Annotated[type, ..., wire(...)]``."""
    if typing.get_origin(annotation) is Annotated:
        base, *metas = typing.get_args(annotation)
        own = [m for m in metas if _is_spec(m)]
        if own:
            others = [m for m in metas if not _is_spec(m)]
            return (Annotated[(base, *others)] if others else base), own[-1]
    return annotation, None


def _message_spec_of(tp: Any) -> MessageSpec | None:
    return getattr(tp, "__wire__", None) if isinstance(tp, type) else None


def _wire_type(tp: Any) -> Any:
    """``tp`` with every declared message inside it replaced by that message's wire Struct."""
    spec = _message_spec_of(tp)
    if spec is not None:
        return spec.wire_type
    origin = typing.get_origin(tp)
    if origin is Annotated:
        base, *metas = typing.get_args(tp)
        return Annotated[(_wire_type(base), *metas)]
    if origin in (typing.Union, types.UnionType):
        args = tuple(_wire_type(a) for a in typing.get_args(tp))
        return typing.Union[args]  # noqa: UP007 (built from a tuple)
    if origin in (list, tuple, dict):
        args = tuple(_wire_type(a) for a in typing.get_args(tp))
        return origin[args] if args else origin
    return tp


def _without_none(tp: Any) -> Any:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = tuple(a for a in typing.get_args(tp) if a is not type(None))
        return args[0] if len(args) == 1 else typing.Union[args]  # noqa: UP007
    return tp


def _converter(tp: Any) -> Callable[[Any], Any] | None:
    """Turns a decoded value of wire type ``_wire_type(tp)`` into one of ``tp`` (None: as is)."""
    spec = _message_spec_of(tp)
    if spec is not None:
        return spec.convert
    origin = typing.get_origin(tp)
    if origin is Annotated:
        return _converter(typing.get_args(tp)[0])
    if origin in (typing.Union, types.UnionType):
        convs = [(a, _converter(a)) for a in typing.get_args(tp)]
        convs = [(a, c) for a, c in convs if c is not None]
        if not convs:
            return None
        if len(convs) == 1:
            (arg, conv) = convs[0]
            wired = _wire_type(arg)
            return lambda v: conv(v) if type(v) is wired else v
        raise TypeError(f"a union of several messages cannot be converted: {tp}")
    if origin is list:
        (item,) = typing.get_args(tp) or (Any,)
        conv = _converter(item)
        return None if conv is None else (lambda v: [conv(x) for x in v])
    return None


def _encoder(tp: Any) -> Callable[[Any], Any] | None:
    """Turns an attribute of type ``tp`` into what goes on the wire (None: as is)."""
    spec = _message_spec_of(tp)
    if spec is not None:
        return spec.encode
    origin = typing.get_origin(tp)
    if origin is Annotated:
        return _encoder(typing.get_args(tp)[0])
    if origin in (typing.Union, types.UnionType):
        encs = [e for e in map(_encoder, typing.get_args(tp)) if e is not None]
        if len(encs) == 1:
            enc = encs[0]
            return lambda v: None if v is None else enc(v)
        return None
    if origin is list:
        (item,) = typing.get_args(tp) or (Any,)
        enc = _encoder(item)
        return None if enc is None else (lambda v: [enc(x) for x in v])
    return None


def declare(cls: type, *, version: int, versioned: bool = True,
            post: Callable[[Any], None] | None = None) -> MessageSpec:
    """Reads the dataclass ``cls`` as a message declaration and builds its wire Struct,
    decoder, converter and encoder (``post``, if given, checks a decoded message across
    fields and raises on what the field types cannot say)."""
    hints = typing.get_type_hints(cls, include_extras=True)
    fields = []
    for f in dataclasses.fields(cls):
        tp, meta = _split(hints[f.name])
        extra = (meta.extra or {}) if meta is not None else {}
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING
            else dataclasses.MISSING)
        if extra.get("optional") and default is dataclasses.MISSING:
            raise TypeError(f"{cls.__name__}.{f.name}: an optional field needs a default")
        fields.append(FieldSpec(attr=f.name, key=extra.get("name") or f.name, type=tp,
                                meta=meta, optional=bool(extra.get("optional")),
                                default=default))
    spec = MessageSpec(cls=cls, name=cls.__name__, versioned=versioned, fields=fields,
                       version=version)

    struct_fields: list[tuple] = [("v", Literal[version])] if versioned else []
    for f in fields:
        # An optional field is either absent or a value: never nil on the wire (a nil where
        # a map or string belongs is refused, as any other wrong type).
        wtype = _wire_type(_without_none(f.type) if f.optional else f.type)
        if f.meta is not None:
            wtype = Annotated[wtype, f.meta]
        if f.optional:
            default = msgspec.field(default=f.default, name=f.key) if f.key != f.attr \
                else f.default
            if isinstance(f.default, (list, dict)):
                default = msgspec.field(default_factory=type(f.default), name=f.key)
            struct_fields.append((f.attr, wtype, default))
        elif f.key != f.attr:
            struct_fields.append((f.attr, wtype, msgspec.field(name=f.key)))
        else:
            struct_fields.append((f.attr, wtype))
    # Required fields first, as a Struct needs them; kw_only keeps the declared order.
    spec.wire_type = msgspec.defstruct(f"{cls.__name__}Wire", struct_fields, kw_only=True,
                                       module=cls.__module__)
    spec.decoder = msgspec.msgpack.Decoder(spec.wire_type)

    order = [f.attr for f in fields]
    skip = 1 if versioned else 0
    convs = [(i, c) for i, c in enumerate(_converter(f.type) for f in fields) if c is not None]
    unique = [i for i, f in enumerate(fields) if f.extra.get("unique")]
    wire_order = [s[0] for s in struct_fields][skip:]
    if wire_order != order:  # astuple follows the Struct's order
        raise AssertionError(f"{cls.__name__}: wire order {wire_order} != {order}")

    def convert(w: Any) -> Any:
        values = astuple(w)[skip:]
        if convs:
            values = list(values)
            for i, conv in convs:
                values[i] = conv(values[i])
        for i in unique:
            if len(set(values[i])) != len(values[i]):
                raise msgspec.ValidationError(
                    f"Items must be unique - at `$.{fields[i].key}`")
        message = cls(*values)
        if post is not None:
            post(message)
        return message

    spec.convert = convert

    spec.encode = _make_encoder(cls.__name__, fields, version if versioned else None)
    return spec


def _make_encoder(name: str, fields: list[FieldSpec], version: int | None) -> Callable:
    """``to_wire`` of a message: generated source, as fast as a hand-written dict literal
    (the world encodes every robot's Sense each tick)."""
    env: dict[str, Any] = {}
    items = [f'"v": {version!r}'] if version is not None else []
    late = []
    for i, f in enumerate(fields):
        enc = f.extra.get("encode") or _encoder(f.type)
        value = f"self.{f.attr}"
        if enc is not None:
            env[f"_enc{i}"] = enc
            value = f"_enc{i}({value})"
        if f.optional:  # left out at its default
            env[f"_default{i}"] = f.default
            late.append(f"    if self.{f.attr} != _default{i}:\n"
                        f"        out[{f.key!r}] = {value}\n")
        else:
            items.append(f"{f.key!r}: {value}")
    source = (f"def to_wire(self) -> dict:\n    out = {{{', '.join(items)}}}\n"
              + "".join(late) + "    return out\n")
    exec(compile(source, f"<{name}.to_wire>", "exec"), env)  # noqa: S102 (our own source)
    encode = env["to_wire"]
    encode.__doc__ = f"The wire map of this {name} (its declared fields, optional ones left " \
                     "out at their default)."
    return encode


# ---------------------------------------------------------------------------
# Rejection reasons


_AT = re.compile(r"(?P<what>.*?) - at `\$(?P<path>[^`]*)`$", re.S)
_MISSING = re.compile(r"Object missing required field `(?P<name>[^`]*)`")


def reason(exc: Exception) -> str:
    """msgspec's error as a reason that names the field: ``field 'speed_step': expected
    `int`, got `float```, ``missing field 'retrace'``, ``field 'turn' must be finite``."""
    text = str(exc)
    m = _AT.match(text)
    what, path = (m["what"], m["path"].lstrip(".")) if m else (text, "")
    missing = _MISSING.fullmatch(what)
    if missing:
        name = f"{path}.{missing['name']}" if path else missing["name"]
        return f"missing field {name!r}"
    if any(bound in what for bound in _FINITE_BOUNDS):
        return f"field {path!r} must be finite"
    if not path:
        key = re.fullmatch(r"(?P<what>.*) - at `key` in `\$(?P<path>[^`]*)`", text)
        if key:  # a map key that is not a string
            where = f" in field {key['path'].lstrip('.')!r}" if key["path"] else ""
            return f"map keys must be strings{where}: {key['what'][:1].lower()}" \
                   f"{key['what'][1:]}"
        return what
    return f"field {path!r}: {what[:1].lower()}{what[1:]}"


# ---------------------------------------------------------------------------
# Documentation: PROTOCOL.md's field tables


def _meta_of(tp: Any) -> tuple[Any, list[msgspec.Meta]]:
    metas: list[msgspec.Meta] = []
    while typing.get_origin(tp) is Annotated:
        tp, *more = typing.get_args(tp)
        metas.extend(m for m in more if isinstance(m, msgspec.Meta))
    return tp, metas


def _num(value: float) -> str:
    return f"{value:,}" if isinstance(value, int) and abs(value) >= 10_000 else repr(value)


def describe(tp: Any, metas: Iterable[msgspec.Meta] = (), top: bool = True) -> str:
    """A type and its constraints as PROTOCOL.md writes them (``int ≥ 0``, ``list of at most
    100,000 [x, y] pairs of finite numbers``, ...)."""
    tp, inner = _meta_of(tp)
    metas = [*metas, *inner]
    c = {k: getattr(m, k) for m in metas
         for k in ("ge", "le", "min_length", "max_length") if getattr(m, k) is not None}
    is_finite = any((m.extra or {}).get("finite") for m in metas)
    unique = any((m.extra or {}).get("unique") for m in metas)
    spec = _message_spec_of(tp)
    if spec is not None:
        return f"**{spec.name}**"
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        text = " or ".join(describe(a, top=top) for a in rest)
        return f"{text} or nil" if len(rest) < len(args) else text
    if origin is Literal:
        return "one of " + ", ".join(f"`{json.dumps(a)}`" for a in args)
    if tp is bool:
        return "bool"
    if tp is int:
        lo, hi = c.get("ge"), c.get("le")
        if lo is not None and hi is not None:
            return f"int in {_num(lo)}..{_num(hi)}"
        return "int" + (f" ≥ {_num(lo)}" if lo is not None else "") + \
            (f" ≤ {_num(hi)}" if hi is not None else "")
    if tp is float:
        text = "finite number" if is_finite else "number"
        return f"{text} (int or float)" if top else text
    if tp is str:
        return "string"
    if tp is bytes:
        return "bin"
    if tp in (dict, Any) or origin is dict:
        return "map" if tp is not Any else "any"
    if origin is tuple:
        return "[" + ", ".join(describe(a, top=False) for a in args) + "]"
    if tp is list or origin is list:
        if not args:
            return "list"
        item = describe(args[0], top=False)
        lo, hi = c.get("min_length"), c.get("max_length")
        if lo is not None and lo == hi:
            size = f"{_num(lo)} × "
        else:
            size = (f"at most {_num(hi)} × " if hi is not None else "") or \
                   (f"at least {_num(lo)} × " if lo is not None else "")
        text = f"list of {size}{item}"
        return text + (", each at most once" if unique else "")
    return getattr(tp, "__name__", str(tp))


def table(spec: MessageSpec) -> str:
    """The markdown field table of one message."""
    rows = ["| field | type | meaning |", "|---|---|---|"]
    if spec.versioned:
        rows.append(f"| `v` | int | exactly the integer {spec.version} (not {spec.version}.0, "
                    "not `true`) |")
    for f in spec.fields:
        kind = describe(_without_none(f.type) if f.optional else f.type,
                        [f.meta] if f.meta is not None else [])
        notes = []
        if f.optional:
            notes.append("optional")
        if f.extra.get("since"):
            notes.append(f.extra["since"])
        if notes:
            kind += f" ({', '.join(notes)})"
        meaning = (f.meta.description if f.meta is not None else "") or ""
        rows.append(f"| `{f.key}` | {kind} | {meaning} |")
    return "\n".join(rows)


def _marker(name: str) -> tuple[str, str]:
    return (f"<!-- fields:{name} (generated from antnav/protocol.py: python -m antnav.schema "
            "markdown --write docs/PROTOCOL.md) -->", f"<!-- /fields:{name} -->")


_BLOCK = re.compile(r"<!-- fields:(?P<name>\w+) [^\n]*-->\n.*?<!-- /fields:(?P=name) -->", re.S)


def render_markdown(text: str, specs: dict[str, MessageSpec]) -> str:
    """``text`` with every ``fields:<Message>`` block replaced by the declared table."""

    def block(m: re.Match) -> str:
        name = m["name"]
        if name not in specs:
            raise KeyError(f"docs name a message antnav/protocol.py does not declare: {name}")
        start, end = _marker(name)
        return f"{start}\n{table(specs[name])}\n{end}"

    return _BLOCK.sub(block, text)


def documented(text: str) -> set[str]:
    return {m["name"] for m in _BLOCK.finditer(text)}


# ---------------------------------------------------------------------------
# JSON schemas (recordings)


def _inline(node: Any, defs: dict) -> Any:
    """A JSON schema with its ``$ref``s replaced by their definitions (not every viewer
    resolves references), each titled ``antnav.<Message>``."""
    if isinstance(node, dict):
        if "$ref" in node:
            name = node["$ref"].rsplit("/", 1)[-1]
            return {"title": f"antnav.{name.removesuffix('Wire')}", **_inline(defs[name], defs)}
        out = {}
        for k, v in node.items():
            if k in ("minimum", "maximum") and repr(float(v)) in _FINITE_BOUNDS:
                continue  # the finite range: JSON has no NaN or infinity anyway
            if k == "title":
                continue  # the wire Struct's own name
            out[k] = _inline(v, defs)
        kinds = {type(v) for v in out.get("enum", ())}
        if "type" not in out and len(kinds) == 1:  # viewers read a field's type from "type"
            out = {"type": {int: "integer", str: "string"}.get(kinds.pop(), "number"), **out}
        return out
    if isinstance(node, list):
        return [_inline(v, defs) for v in node]
    return node


def json_schema(spec: MessageSpec, title: str | None = None) -> dict:
    """The JSON schema of one message as recorded (self-contained: no ``$ref``; binary
    fields as base64 strings)."""
    raw = msgspec.json.schema(spec.wire_type)
    defs = raw.pop("$defs", {})
    body = _inline(raw, defs)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": title or f"antnav.{spec.name}", **body}


# ---------------------------------------------------------------------------
# Command line


def main(argv: list[str] | None = None) -> int:
    from . import protocol

    parser = argparse.ArgumentParser(prog="python -m antnav.schema", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True)
    md = sub.add_parser("markdown", help="the field tables of docs/PROTOCOL.md")
    where = md.add_mutually_exclusive_group()
    where.add_argument("--write", metavar="FILE", help="rewrite the tables between markers")
    where.add_argument("--check", metavar="FILE",
                       help="exit 1 if FILE's tables differ from the declarations")
    js = sub.add_parser("json", help="the recordings' JSON schemas")
    js.add_argument("name", nargs="?", help="one message (default: all)")
    args = parser.parse_args(argv)

    specs = {m.__wire__.name: m.__wire__ for m in protocol.DECLARED}
    if args.what == "json":
        chosen = [specs[args.name]] if args.name else list(specs.values())
        print(json.dumps({f"antnav.{s.name}": json_schema(s) for s in chosen}, indent=2))
        return 0
    path = args.write or args.check
    if path is None:
        for s in specs.values():
            print(f"### {s.name}\n\n{table(s)}\n")
        return 0
    with open(path, encoding="utf-8") as f:
        text = f.read()
    new = render_markdown(text, specs)
    if args.check:
        if new != text:
            print(f"{path}: field tables differ from antnav/protocol.py; run python -m "
                  f"antnav.schema markdown --write {path}", file=sys.stderr)
            return 1
        return 0
    if new != text:
        with open(path, "w", encoding="utf-8") as f:
            f.write(new)
        print(f"{path}: field tables updated", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
