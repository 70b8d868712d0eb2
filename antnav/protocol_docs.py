"""docs/PROTOCOL.md's field tables and the recordings' JSON schemas, generated from the
messages as antnav/base/protocol.py declares them (which does not import this: decoding and
encoding need none of it; the viewer's recorder does, for the schemas).

    python -m antnav.protocol_docs markdown [--write FILE | --check FILE]
    python -m antnav.protocol_docs json [NAME]

A table lists each field's key on the wire, its type and constraints as PROTOCOL.md writes
them (``int ≥ 0``, ``list of 8 × int in 0..1023``, ``finite number``) and the meaning its
``Meta`` describes; a field with a default is *optional*. ``--check`` exits 1 when a page's
tables are not the declared ones (tests/test_schema.py runs it).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import types
import typing
from typing import Annotated, Any, Literal

import msgspec

from antnav.base import protocol
from antnav.base.console import Parser

_FINITE = (-sys.float_info.max, sys.float_info.max)  # protocol.Finite's bounds


def _metas(tp: Any) -> tuple[Any, list[msgspec.Meta]]:
    """The type inside ``Annotated[...]`` layers, and their constraints."""
    metas: list[msgspec.Meta] = []
    while typing.get_origin(tp) is Annotated:
        tp, *more = typing.get_args(tp)
        metas.extend(m for m in more if isinstance(m, msgspec.Meta))
    return tp, metas


def _num(value: float) -> str:
    return f"{value:,}" if isinstance(value, int) and abs(value) >= 10_000 else repr(value)


def describe(annotation: Any, top: bool = True) -> str:
    """A field's type and constraints as PROTOCOL.md writes them."""
    tp, metas = _metas(annotation)
    c = {k: getattr(m, k) for m in metas for k in ("ge", "le", "min_length", "max_length")
         if getattr(m, k) is not None}
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if isinstance(tp, type) and issubclass(tp, protocol.Message):
        return f"**{tp.__name__}**"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(describe(a, top) for a in args if a is not msgspec.UnsetType)
    if origin is Literal:
        return "one of " + ", ".join(f"`{json.dumps(a)}`" for a in args)
    if tp is int:
        lo, hi = c.get("ge"), c.get("le")
        if lo is not None and hi is not None:
            return f"int in {_num(lo)}..{_num(hi)}"
        return "int" + (f" ≥ {_num(lo)}" if lo is not None else "")
    if tp is float:
        text = "finite number" if (c.get("ge"), c.get("le")) == _FINITE else "number"
        return f"{text} (int or float)" if top else text
    if tp is list or origin is list:
        if not args:
            return "list"
        lo, hi = c.get("min_length"), c.get("max_length")
        size = f"{_num(lo)} × " if lo is not None and lo == hi else \
            f"at most {_num(hi)} × " if hi is not None else ""
        return f"list of {size}{describe(args[0], top=False)}"
    if origin is tuple:
        return "[" + ", ".join(describe(a, top=False) for a in args) + "]"
    return {bool: "bool", str: "string", dict: "map"}.get(tp, getattr(tp, "__name__", str(tp)))


def table(cls: type[msgspec.Struct]) -> str:
    """The markdown field table of one message."""
    rows = ["| field | type | meaning |", "|---|---|---|"]
    tag = cls.__struct_config__.tag
    if tag is not None:
        rows.append(f"| `{cls.__struct_config__.tag_field}` | int | exactly the integer {tag} "
                    f"(not {tag}.0, not `true`) |")
    hints = typing.get_type_hints(cls, include_extras=True)
    for f in msgspec.structs.fields(cls):
        metas = _metas(hints[f.name])[1]
        kind = describe(hints[f.name])
        since = [m.extra["since"] for m in metas if m.extra and "since" in m.extra]
        notes = ([] if f.required else ["optional"]) + since
        if notes:
            kind += f" ({', '.join(notes)})"
        meaning = next((m.description for m in metas if m.description), "")
        rows.append(f"| `{f.encode_name}` | {kind} | {meaning} |")
    return "\n".join(rows)


_BLOCK = re.compile(r"<!-- fields:(?P<name>\w+) [^\n]*-->\n.*?<!-- /fields:(?P=name) -->", re.S)
MESSAGES = {cls.__name__: cls for cls in protocol.DECLARED}


def render_markdown(text: str) -> str:
    """``text`` with every ``fields:<Message>`` block replaced by the declared table."""

    def block(m: re.Match) -> str:
        name = m["name"]
        if name not in MESSAGES:
            raise KeyError(f"docs name a message antnav/base/protocol.py does not declare: {name}")
        return (f"<!-- fields:{name} (generated from antnav/base/protocol.py: python -m "
                f"antnav.protocol_docs markdown --write docs/PROTOCOL.md) -->\n"
                f"{table(MESSAGES[name])}\n<!-- /fields:{name} -->")

    return _BLOCK.sub(block, text)


def documented(text: str) -> set[str]:
    return {m["name"] for m in _BLOCK.finditer(text)}


def _inline(node: Any, defs: dict) -> Any:
    """A JSON schema with its ``$ref``s replaced by their definitions (not every viewer
    resolves references), each titled ``antnav.<Message>``."""
    if isinstance(node, list):
        return [_inline(v, defs) for v in node]
    if not isinstance(node, dict):
        return node
    if "$ref" in node:
        name = node["$ref"].rsplit("/", 1)[-1]
        rest = {k: v for k, v in node.items() if k != "$ref"}
        return {"title": f"antnav.{name}", **_inline({**defs[name], **rest}, defs)}
    out = {k: _inline(v, defs) for k, v in node.items() if k != "title"
           and not (k in ("minimum", "maximum") and v in _FINITE)}  # JSON has no NaN anyway
    kinds = {type(v) for v in out.get("enum", ())}
    if "type" not in out and len(kinds) == 1:  # viewers read a field's type from "type"
        out = {"type": {int: "integer", str: "string"}.get(kinds.pop(), "number"), **out}
    return out


def json_schema(cls: type) -> dict:
    """The JSON schema of one message as recorded (self-contained: no ``$ref``)."""
    raw = msgspec.json.schema(cls)
    # A definition's description is its class's docstring, written for Python readers.
    defs = {name: {k: v for k, v in d.items() if k != "description"}
            for name, d in raw.pop("$defs", {}).items()}
    body = _inline(raw, defs)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **body}


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python -m antnav.protocol_docs", description=__doc__,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True)
    md = sub.add_parser("markdown", help="the field tables of docs/PROTOCOL.md")
    where = md.add_mutually_exclusive_group()
    where.add_argument("--write", metavar="FILE", help="rewrite the tables between markers")
    where.add_argument("--check", metavar="FILE",
                       help="exit 1 if FILE's tables differ from the declarations")
    js = sub.add_parser("json", help="the recordings' JSON schemas")
    js.add_argument("name", nargs="?", choices=sorted(MESSAGES), help="one message (default: all)")
    args = parser.parse_args(argv)

    if args.what == "json":
        chosen = [args.name] if args.name else list(MESSAGES)
        print(json.dumps({f"antnav.{n}": json_schema(MESSAGES[n]) for n in chosen}, indent=2))
        return 0
    path = args.write or args.check
    if path is None:
        for name, cls in MESSAGES.items():
            print(f"### {name}\n\n{table(cls)}\n")
        return 0
    with open(path, encoding="utf-8") as f:
        text = f.read()
    new = render_markdown(text)
    if args.check:
        if new != text:
            print(f"{path}: field tables differ from antnav/base/protocol.py; run python -m "
                  f"antnav.protocol_docs markdown --write {path}", file=sys.stderr)
            return 1
        return 0
    if new != text:
        with open(path, "w", encoding="utf-8") as f:
            f.write(new)
        print(f"{path}: field tables updated", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
