"""Reading the YAML that users hand to mmplan (experiments, sweep specs, ``--set`` values).

Hostile or broken input ends in one ``ConfigError`` line, never a hang, a
MemoryError or a traceback: only regular files are read (a FIFO or device
would block or never end), at most MAX_FILE_BYTES of them, as UTF-8; a
mapping may not repeat a key; aliases may not expand the document beyond
MAX_EXPANDED_SIZE (the "billion laughs") nor nest deeper than MAX_DEPTH.
Floats follow YAML 1.2 (``1e-3`` is a number, not a string).

Parsing uses libyaml's event parser when PyYAML has it (about 20 times
faster than the pure-Python one), composed into nodes here without
recursion: libyaml's own composer overflows the C stack on deep nesting.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml

from mmplan.config_base import short_repr, short_text
from mmplan.errors import ConfigError

MAX_FILE_BYTES = 2 * 1024 * 1024  # an experiment is a few kB; a world of 30,000 boxes still fits (read in about 20 s)
MAX_EXPANDED_SIZE = 16 * 1024 * 1024  # characters of scalars plus 8 per node, aliases expanded
MAX_DEPTH = 64  # nesting levels (an experiment uses 4)

_MERGE_TAG = "tag:yaml.org,2002:merge"
_FLOAT_TAG = "tag:yaml.org,2002:float"
_FLOAT_1_2 = re.compile(
    r"^[-+]?(?:[0-9][0-9_]*\.[0-9_]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?$"  # 1.5, .5, 1.5e3, 1.e-3
    r"|^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$"  # 1e-3 (a string in YAML 1.1)
    r"|^[-+]?\.(?:inf|Inf|INF)$|^\.(?:nan|NaN|NAN)$"
)


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 floats (PyYAML reads ``1e-3`` as a string)."""


_Loader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != _FLOAT_TAG]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(_FLOAT_TAG, _FLOAT_1_2, list("-+0123456789."))




def _check_tree(node: yaml.Node, source: str) -> None:
    """Refuse duplicate keys, runaway alias expansion, recursive aliases and deep nesting."""
    sizes: dict[int, int] = {}
    active: set[int] = set()

    def size(n: yaml.Node, depth: int) -> int:
        key = id(n)
        if key in sizes:
            return sizes[key]
        if key in active:
            raise ConfigError(f"{source}: an alias refers to its own anchor (line {n.start_mark.line + 1})")
        if depth > MAX_DEPTH:
            raise ConfigError(f"{source}: nested more than {MAX_DEPTH} levels deep (line {n.start_mark.line + 1})")
        if isinstance(n, yaml.ScalarNode):
            total = 8 + len(n.value)
        else:
            active.add(key)
            total = 8
            if isinstance(n, yaml.MappingNode):
                seen: dict[tuple[str, str], int] = {}
                for k, _ in n.value:
                    if isinstance(k, yaml.ScalarNode) and k.tag != _MERGE_TAG:
                        if (k.tag, k.value) in seen:
                            raise ConfigError(
                                f"{source}: duplicate key '{short_text(k.value)}' at line {k.start_mark.line + 1}"
                                f" (first at line {seen[(k.tag, k.value)]})"
                            )
                        seen[(k.tag, k.value)] = k.start_mark.line + 1
                children = [c for pair in n.value for c in pair]
            else:
                children = n.value
            for child in children:
                total += size(child, depth + 1)
                if total > MAX_EXPANDED_SIZE:
                    raise ConfigError(
                        f"{source}: too large once its aliases are expanded (more than {MAX_EXPANDED_SIZE // 2**20} MiB; an alias bomb?)"
                    )
            active.discard(key)
        sizes[key] = total
        return total

    size(node, 0)


_EVENT_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _compose(text: str, source: str, resolver: yaml.SafeLoader) -> yaml.Node | None:
    """The node graph of the single document in ``text``, built from parser events with an explicit stack."""
    anchors: dict[str, yaml.Node] = {}
    stack: list[list[Any]] = []  # [open collection, its pending mapping key or None]
    root: yaml.Node | None = None
    documents = 0

    def attach(node: yaml.Node) -> None:
        nonlocal root
        if not stack:
            root = node
            return
        top = stack[-1]
        if isinstance(top[0], yaml.SequenceNode):
            top[0].value.append(node)
        elif top[1] is None:
            top[1] = node
        else:
            top[0].value.append((top[1], node))
            top[1] = None

    def tag_of(event: Any, kind: type) -> str:
        if event.tag is None or event.tag == "!":
            return resolver.resolve(kind, getattr(event, "value", None), event.implicit)
        return event.tag

    for event in yaml.parse(text, Loader=_EVENT_LOADER):
        if isinstance(event, yaml.DocumentStartEvent):
            documents += 1
            if documents > 1:
                raise ConfigError(f"{source}: more than one YAML document (line {event.start_mark.line + 1}); expected one")
        elif isinstance(event, yaml.AliasEvent):
            if event.anchor not in anchors:
                raise ConfigError(f"{source}: alias *{short_text(event.anchor)} has no anchor (line {event.start_mark.line + 1})")
            attach(anchors[event.anchor])
        elif isinstance(event, yaml.ScalarEvent):
            node = yaml.ScalarNode(tag_of(event, yaml.ScalarNode), event.value, event.start_mark, event.end_mark, style=event.style)
            if event.anchor is not None:
                anchors[event.anchor] = node
            attach(node)
        elif isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            kind = yaml.SequenceNode if isinstance(event, yaml.SequenceStartEvent) else yaml.MappingNode
            node = kind(tag_of(event, kind), [], event.start_mark, event.end_mark, flow_style=event.flow_style)
            if event.anchor is not None:
                anchors[event.anchor] = node
            attach(node)
            stack.append([node, None])
            if len(stack) > MAX_DEPTH:
                raise ConfigError(f"{source}: nested more than {MAX_DEPTH} levels deep (line {event.start_mark.line + 1})")
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            stack.pop()[0].end_mark = event.end_mark
    return root


def parse_yaml(text: str, source: str) -> Any:
    """Parse one YAML document (None if empty) under the rules above."""
    loader = _Loader("")  # resolves tags and constructs Python values
    try:
        node = _compose(text, source, loader)
        if node is None:
            return None
        _check_tree(node, source)
        return loader.construct_document(node)
    except ConfigError:
        raise
    except RecursionError:
        raise ConfigError(f"{source}: nested too deeply") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        problem = getattr(exc, "problem", None)
        raise ConfigError(f"{source}: not valid YAML{where}" + (f" ({short_text(problem)})" if problem else "")) from None
    except (ValueError, OverflowError) as exc:  # e.g. an integer of more than 4300 digits
        raise ConfigError(f"{source}: not valid YAML ({short_text(exc)})") from None
    finally:
        loader.dispose()


def read_text_file(path: Any, what: str) -> tuple[Path, str]:
    """(path, its text) for a regular UTF-8 file of at most MAX_FILE_BYTES; ConfigError otherwise.

    ``what`` names the expected content with its article ("an experiment file")."""
    if not isinstance(path, (str, os.PathLike)):
        raise ConfigError(f"expected the path of {what}, got {type(path).__name__} {short_repr(path)}")
    if os.fspath(path) in ("", b""):
        raise ConfigError(f"expected the path of {what}, got an empty path")
    path = Path(os.fsdecode(path))
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # O_NONBLOCK: opening a FIFO does not wait for a writer
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise ConfigError(f"{path}: is a directory, expected {what}")
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(f"{path}: not a regular file (a FIFO, socket or device), expected {what}")
        if info.st_size > MAX_FILE_BYTES:
            raise ConfigError(f"{path}: {info.st_size} bytes, more than the {MAX_FILE_BYTES // 2**20} MiB allowed for {what}")
        chunks, total = [], 0
        while total <= MAX_FILE_BYTES:
            chunk = os.read(fd, MAX_FILE_BYTES + 1 - total)
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        if total > MAX_FILE_BYTES:  # a file that grows, or a /proc-style file reporting size 0
            raise ConfigError(f"{path}: more than the {MAX_FILE_BYTES // 2**20} MiB allowed for {what}")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    try:
        return path, data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})") from None


def load_yaml_file(path: Any, what: str) -> tuple[Path, Any]:
    """(path, parsed YAML) of a file read by ``read_text_file``."""
    path, text = read_text_file(path, what)
    return path, parse_yaml(text, str(path))
