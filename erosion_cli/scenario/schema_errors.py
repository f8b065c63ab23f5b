"""From pydantic's validation errors to the user's messages: where, which field, what was expected.

Every problem of a scenario file is reported at once, each as
``file:line:column: field: message``:

* the field path is the one of the file (``obstacles[0].radius``): the
  union-member tags that pydantic inserts into locations (``'sphere'``,
  ``'list[float]'``) are left out;
* the line and column come from the YAML node tree;
* a misspelt key, discriminator (``type``, ``shape``, ``method``) or literal
  gets a did-you-mean; a misspelt key is one problem, not also a missing field;
* a value that matches no member of a plain union (``g: 1.0 | [...] | [[...]]``)
  is one problem: the error of the member that matched furthest.
"""

from __future__ import annotations

import difflib
import re
from typing import Iterable

import yaml

from ..errors import InputError


def yaml_position(root: yaml.Node | None, loc: tuple, at_key: bool = False) -> tuple[int | None, int | None]:
    """1-based (line, column) of the node at location ``loc`` in a YAML tree.

    Keys absent from the tree (tags, missing fields) are skipped; the deepest
    node found is returned. With ``at_key`` the position of the last mapping key
    itself is returned (for unknown keys).
    """
    node = root
    best = node
    for i, key in enumerate(loc):
        if isinstance(node, yaml.MappingNode):
            pair = next(((k, v) for k, v in node.value if k.value == key), None)
            if pair is None:
                continue
            if at_key and i == len(loc) - 1:
                best = pair[0]
                break
            node = pair[1]
        elif isinstance(node, yaml.SequenceNode) and isinstance(key, int):
            if not 0 <= key < len(node.value):
                break
            node = node.value[key]
        else:
            break
        best = node
    if best is None:
        return None, None
    return best.start_mark.line + 1, best.start_mark.column + 1


def format_loc(loc: tuple) -> str:
    """Dotted field path such as ``obstacles[2].radius`` from a location of the file."""
    out = ""
    for key in loc:
        out += f"[{key}]" if isinstance(key, int) else ("." if out else "") + str(key)
    return out


def parse_loc(field: str | None) -> tuple:
    """The location of a dotted field path such as ``obstacles[2].radius`` (the inverse of :func:`format_loc`).

    ``None``, ``""`` and ``"<root>"`` are the document itself, ``()``.
    """
    if not field or field == "<root>":
        return ()
    return tuple(int(index) if index else key for key, index in re.findall(r"([^.\[\]]+)|\[(\d+)\]", field))


def field_path(data: object, loc: tuple, kind: str) -> tuple[tuple, tuple | None]:
    """The location of the file's field that a pydantic location points at.

    Parameters
    ----------
    data : object
        The document as loaded.
    loc : tuple
        pydantic's location.
    kind : str
        pydantic's error type (a missing field's last key is not in the data).

    Returns
    -------
    (tuple, tuple or None)
        The location without tags, and, when the location passes through a
        member of a plain union, the location of the union's field (else None).
        A discriminated union's tag is the value of a key of the mapping it
        selects (``shape: sphere``); any other key that is not in the data is a
        plain union's member.
    """
    node, out, union = data, [], None
    for i, key in enumerate(loc):
        if isinstance(node, list) and isinstance(key, int) and 0 <= key < len(node):
            out.append(key)
            node = node[key]
        elif isinstance(node, dict) and key in node:
            out.append(key)
            node = node[key]
        elif i == len(loc) - 1 and kind == "missing":
            out.append(key)
        elif not (isinstance(node, dict) and key in {str(v) for v in node.values()}) and union is None:
            union = tuple(out)
    return tuple(out), union


def _suggestion(word: str, candidates: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, sorted(set(candidates)), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _found(value: object) -> str:
    return type(value).__name__ if isinstance(value, (dict, list)) else repr(value)


def selecting_tag(data: object, raw_loc: tuple, loc: tuple) -> tuple[str, str] | None:
    """The ``key: value`` that selected the kind of the mapping holding ``loc``'s last key, if any.

    ``raw_loc`` is pydantic's location, with the tags of discriminated unions
    (``('tube', 'rate', 'lmi', 'samples')``); ``loc`` is the same without them
    (:func:`field_path`). The tag is a value of the holding mapping that appears
    in ``raw_loc`` but not in ``loc`` (``('method', 'lmi')``).
    """
    node = data
    for key in loc[:-1]:
        node = node[key]
    if not isinstance(node, dict):
        return None
    tags = {str(k) for k in raw_loc[len(loc) - 1:-1] if k not in loc}
    return next(((str(k), str(v)) for k, v in node.items() if isinstance(v, str) and v in tags), None)


def _unknown_key(key: str, field_names: set[str], missing_siblings: list[str], tag: tuple[str, str] | None) -> str:
    """The message for an unknown key: a missing sibling it may misspell first, then a field of another kind.

    A key that is a field elsewhere in the schema (``samples`` under
    ``method: lmi``) is never offered as its own correction.
    """
    hint = _suggestion(key, missing_siblings)
    if not hint and key in field_names:  # a real field, of another section or of another kind than this one
        owner = f"{tag[0]} {tag[1]!r}" if tag is not None else "this section"
        return f"unknown key {key!r}: {owner} has no such field (it is one elsewhere in the schema); remove it"
    hint = hint or _suggestion(key, field_names - {key})
    return f"unknown key {key!r}{hint or ' (see docs/scenario.md for the fields)'}"


def _describe(error: dict, field_names: set[str], missing_siblings: list[str],
              tag: tuple[str, str] | None = None) -> str:
    """The message of one error (after its location was resolved); ``tag`` selected the kind of its mapping."""
    kind, text, ctx = error["type"], error["msg"], error.get("ctx") or {}
    if kind == "missing":
        return "required field is missing"
    if kind == "extra_forbidden":
        return _unknown_key(str(error["loc"][-1]), field_names, missing_siblings, tag)
    if kind == "union_tag_invalid":
        expected = re.findall(r"'([^']*)'", ctx["expected_tags"])
        tag, key = str(ctx["tag"]), ctx["discriminator"].strip("'")
        return f"unknown {key} {tag!r}{_suggestion(tag, expected)}; expected one of {', '.join(map(repr, expected))}"
    if kind == "union_tag_not_found":
        return "required field is missing (it selects the kind of entry)"
    if kind == "literal_error":
        expected = re.findall(r"'([^']*)'", ctx.get("expected", ""))
        return f"{text}; found {_found(error.get('input'))}{_suggestion(str(error.get('input')), expected)}"
    if kind == "value_error":
        return text.removeprefix("Value error, ")
    return f"{text}; found {_found(error.get('input'))}"


def schema_problems(errors: list[dict], data: object, root: yaml.Node | None, source: str,
                    field_names: set[str]) -> list[InputError]:
    """One :class:`InputError` per problem that pydantic found in a scenario document.

    Parameters
    ----------
    errors : list of dict
        ``ValidationError.errors()``.
    data : object
        The document as loaded (to tell tags from fields).
    root : yaml.Node
        Its node tree (for positions).
    source : str
        The file name.
    field_names : set of str
        Every field name of the schema (for spelling suggestions).
    """
    resolved = []
    for e in errors:
        loc, union = field_path(data, tuple(e["loc"]), e["type"])
        if e["type"] in ("union_tag_invalid", "union_tag_not_found"):
            loc += (e["ctx"]["discriminator"].strip("'"),)
        resolved.append((loc, union, e))
    # Of a plain union's member errors keep the one that got furthest into the value.
    best: dict[tuple, tuple] = {}
    for r in resolved:
        loc, union, _ = r
        if union is not None and (union not in best or len(loc) > len(best[union][0])):
            best[union] = r
    kept = [r for r in resolved if r[1] is None or best[r[1]] is r]
    # A misspelt key is also reported as a missing field next to it: report it once, as the typo.
    missing = {loc: e for loc, _, e in kept if e["type"] == "missing"}
    out, dropped = [], set()
    for loc, _, e in kept:
        if e["type"] != "extra_forbidden":
            continue
        siblings = [str(m[-1]) for m in missing if m[:-1] == loc[:-1]]
        close = difflib.get_close_matches(str(loc[-1]), siblings, n=1)
        dropped.update(loc[:-1] + (c,) for c in close)
    for loc, _, e in kept:
        if e["type"] == "missing" and loc in dropped:
            continue
        siblings = [str(m[-1]) for m in missing if m[:-1] == loc[:-1]]
        line, column = yaml_position(root, loc, at_key=e["type"] == "extra_forbidden")
        tag = selecting_tag(data, tuple(e["loc"]), loc) if e["type"] == "extra_forbidden" else None
        out.append(InputError(source, _describe(e, field_names, siblings, tag), field=format_loc(loc) or "<root>",
                              line=line, column=column))
    return out
