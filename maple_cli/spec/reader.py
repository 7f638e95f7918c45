"""Reading YAML safely: bounded, located, and with keys that mean what they say.

Every YAML file the project loads (specs, their parents, baselines.yaml, budgets.yaml,
primitives, plans) and every `--set` value goes through `parse_yaml`. It builds the Python
data straight from the parser's event stream, in one pass and without recursion, and
checks its limits as it goes, before anything is expanded:

- at most `MAX_FILE_BYTES` of text;
- at most `MAX_NODES` values (mappings, lists and scalars) after alias expansion: an alias
  counts as every value of what it names, so an alias bomb stops at once;
- at most `MAX_DEPTH` levels of nesting, also after alias expansion;
- no alias that refers to the value containing it (a recursive structure), no undefined or
  reused anchor;
- no merge keys (`<<:`) and no tags other than YAML's own (`!!str`, `!!int`, ...).

Mapping keys are names: a key is always the text as written (`on`, `"on"` and `007` stay
the strings "on", "on" and "007"; YAML 1.1 would read True and 7), and it must be a scalar.
Every value remembers where it was written (a `Mark` per path; a mapping entry's is its
key's position), so that a validation error can name the file, line and column.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from maple_cli.spec.errors import Mark, SpecError

MAX_FILE_BYTES = 1 << 20
"""Largest YAML text read, in bytes (1 MiB; the shipped files are a few KiB)."""
MAX_NODES = 100_000
"""Most values (mappings, lists, scalars) one file or `--set` value may hold, counted after
alias expansion (the shipped specs hold a few hundred)."""
MAX_DEPTH = 64
"""Deepest nesting of mappings and lists, counted after alias expansion (specs use 6)."""

Path_ = tuple[Any, ...]

_TAG = "tag:yaml.org,2002:"
_COLLECTION_TAGS = {None, "!", _TAG + "map", _TAG + "seq"}
_SCALAR_TAGS = {_TAG + t for t in ("null", "bool", "int", "float", "str", "timestamp")}
_AS_TEXT = {_TAG + "str", _TAG + "merge", _TAG + "value", _TAG + "timestamp"}
"""Resolved tags whose values are kept as text: a plain `<<` or `=` as a value is a string,
and so is a date (no spec field is a date, and a datetime would not survive spec.yaml)."""
_LOADER: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
"""libyaml's parser when PyYAML has it (about 30 times faster), else PyYAML's own."""


class YamlProblem(Exception):
    """A problem at a place in the text: 0-based line and column, a one-line message and,
    where the problem is in a value, the dotted path of that value (`field`)."""

    def __init__(self, line: int, col: int, message: str, field: str | None = None):
        self.line, self.col, self.message, self.field = line, col, message, field
        super().__init__(f"{line + 1}:{col + 1}: {self.text}")

    @property
    def text(self) -> str:
        """`field: message`, or the message alone when no value is concerned."""
        return f"{self.field}: {self.message}" if self.field else self.message


@dataclass
class _Open:
    """A mapping or list being built."""

    value: dict | list
    path: Path_
    mark: Any
    anchor: str | None
    first_mark: int
    """Index into the list of marks where this collection's own entries begin."""
    first_count: int
    """The node count when it opened (itself included)."""
    key: str | None = None
    """A mapping's key awaiting its value."""
    height: int = 1
    """Levels of nesting from this collection down (1: holds only scalars)."""


@dataclass
class _Anchor:
    value: Any
    path: Path_
    marks: slice
    size: int
    height: int
    where: Any


def dotted(path: Path_) -> str:
    """A path as the field name errors show: `agent.hidden_sizes.0`, `(root)` for ()."""
    return ".".join(str(p) for p in path) or "(root)"


def _tag(tag: str) -> str:
    return "!!" + tag.removeprefix(_TAG) if tag.startswith(_TAG) else tag


def _short(text: str, n: int = 40) -> str:
    return repr(text if len(text) <= n else text[: n - 3] + "...")


class _Builder:
    """Turns parser events into Python values plus a Mark for every path."""

    def __init__(self, file: str):
        self.file = file
        self.stack: list[_Open] = []
        self.marks: list[tuple[Path_, Mark]] = []
        self.anchors: dict[str, _Anchor] = {}
        self.count = 0
        self.root: Any = None
        self.done = False
        self.resolver = yaml.resolver.Resolver()
        self.constructor = yaml.constructor.SafeConstructor()

    # ------------------------------------------------------------------ helpers
    def _mark(self, m: Any) -> Mark:
        return Mark(self.file, m.line + 1, m.column + 1)

    def _count(self, n: int, m: Any, what: str) -> None:
        self.count += n
        if self.count > MAX_NODES:
            raise YamlProblem(
                m.line,
                m.column,
                f"{what} makes the YAML hold more than {MAX_NODES:,} values (aliases counted "
                f"as what they expand to); write less, or fewer nested aliases",
            )

    def _depth(self, height: int, m: Any) -> None:
        if len(self.stack) + height > MAX_DEPTH:
            raise YamlProblem(
                m.line,
                m.column,
                f"nesting deeper than {MAX_DEPTH} levels (aliases expanded); flatten the data",
            )

    def _here(self, m: Any) -> Path_:
        """The path of the value about to be placed (and record where it was written)."""
        if not self.stack:
            return ()
        top = self.stack[-1]
        if isinstance(top.value, list):
            path = (*top.path, len(top.value))
            self.marks.append((path, self._mark(m)))
            return path
        assert top.key is not None
        return (*top.path, top.key)

    def _place(self, value: Any) -> None:
        if not self.stack:
            self.root = value
            return
        top = self.stack[-1]
        if isinstance(top.value, list):
            top.value.append(value)
        else:
            assert top.key is not None
            top.value[top.key] = value
            top.key = None

    def _expects_key(self) -> bool:
        return (
            bool(self.stack)
            and isinstance(self.stack[-1].value, dict)
            and (self.stack[-1].key is None)
        )

    def _key(self, event: Any) -> None:
        m = event.start_mark
        top = self.stack[-1]
        where = dotted(top.path)
        if not isinstance(event, yaml.ScalarEvent):
            kind = "an alias" if isinstance(event, yaml.AliasEvent) else "a mapping or list"
            raise YamlProblem(m.line, m.column, f"a key is {kind}; keys must be names", where)
        if event.anchor is not None:
            raise YamlProblem(m.line, m.column, "an anchor on a key; remove it", where)
        if event.tag not in (None, "!", _TAG + "str"):
            raise YamlProblem(
                m.line,
                m.column,
                f"a key with tag {_tag(event.tag)}; keys are names, remove it",
                where,
            )
        key = event.value
        if event.tag is None and event.implicit[0]:
            tag = self.resolver.resolve(yaml.ScalarNode, key, event.implicit)
            if tag == _TAG + "merge":
                raise YamlProblem(
                    m.line,
                    m.column,
                    "merge keys (<<) are not supported; write the keys out, or use "
                    "`extends:` to inherit a file",
                    where,
                )
        path = (*top.path, key)
        if key in top.value:
            raise YamlProblem(m.line, m.column, "duplicate key", dotted(path))
        self._count(1, m, f"key {_short(key)}")
        top.key = key
        self.marks.append((path, self._mark(m)))

    def _scalar(self, event: Any) -> Any:
        m = event.start_mark
        tag = event.tag
        if tag == "!":
            tag = _TAG + "str"
        elif tag is None:
            tag = self.resolver.resolve(yaml.ScalarNode, event.value, event.implicit)
        elif tag not in _SCALAR_TAGS:
            raise YamlProblem(
                m.line,
                m.column,
                f"tag {_tag(tag)} is not supported; remove it (plain YAML values only)",
            )
        if tag in _AS_TEXT:
            return event.value
        node = yaml.ScalarNode(tag, event.value, m, event.end_mark, event.style)
        try:
            return self.constructor.construct_object(node, deep=True)
        except (yaml.YAMLError, ValueError, TypeError, OverflowError) as exc:
            reason = " ".join(str(getattr(exc, "problem", None) or exc).split())
            raise YamlProblem(
                m.line,
                m.column,
                f"{_short(event.value)} cannot be read as {_tag(tag)} ({reason}); "
                "quote it to make it text",
            ) from None

    def _new_anchor(self, name: str | None, m: Any) -> None:
        """An anchor's name must be new (PyYAML refuses a redefined one)."""
        if name is None:
            return
        first = self.anchors.get(name)
        if first is not None or any(o.anchor == name for o in self.stack):
            line = first.where.line + 1 if first is not None else "above"
            raise YamlProblem(
                m.line,
                m.column,
                f"anchor &{name} is already defined (line {line}); give each anchor its own name",
            )

    def _next_path(self) -> str:
        """The dotted path of the value the next event places."""
        if not self.stack:
            return "(root)"
        top = self.stack[-1]
        if isinstance(top.value, list):
            return dotted((*top.path, len(top.value)))
        return dotted(top.path if top.key is None else (*top.path, top.key))

    # ------------------------------------------------------------------ events
    def feed(self, event: Any) -> None:
        """Take one parser event; a problem in a value names the value's path."""
        try:
            self._feed(event)
        except YamlProblem as problem:
            if problem.field is None:
                problem.field = self._next_path()
            raise

    def _feed(self, event: Any) -> None:
        m = event.start_mark
        if isinstance(event, yaml.DocumentStartEvent) and self.done:
            raise YamlProblem(
                m.line, m.column, "a second YAML document ('---'); keep one document per file"
            )
        if isinstance(event, yaml.DocumentEndEvent):
            self.done = True
        if isinstance(event, yaml.StreamStartEvent | yaml.StreamEndEvent):
            return
        if isinstance(event, yaml.DocumentStartEvent | yaml.DocumentEndEvent):
            return
        if self._expects_key() and not isinstance(event, yaml.MappingEndEvent):
            self._key(event)
            return
        if isinstance(event, yaml.ScalarEvent):
            self._count(1, m, "this value")
            self._new_anchor(event.anchor, m)
            path = self._here(m)
            value = self._scalar(event)
            if event.anchor is not None:
                self.anchors[event.anchor] = _Anchor(value, path, slice(0, 0), 1, 0, m)
            self._place(value)
        elif isinstance(event, yaml.MappingStartEvent | yaml.SequenceStartEvent):
            if event.tag not in _COLLECTION_TAGS:
                raise YamlProblem(
                    m.line, m.column, f"tag {_tag(event.tag)} is not supported; remove it"
                )
            self._count(1, m, "this value")
            self._depth(1, m)
            self._new_anchor(event.anchor, m)
            path = self._here(m)
            value: dict | list = {} if isinstance(event, yaml.MappingStartEvent) else []
            self._place(value)
            self.stack.append(_Open(value, path, m, event.anchor, len(self.marks), self.count))
        elif isinstance(event, yaml.MappingEndEvent | yaml.SequenceEndEvent):
            done = self.stack.pop()
            if self.stack:
                self.stack[-1].height = max(self.stack[-1].height, done.height + 1)
            if done.anchor is not None:
                size = self.count - done.first_count + 1
                span = slice(done.first_mark, len(self.marks))
                self.anchors[done.anchor] = _Anchor(
                    done.value, done.path, span, size, done.height, done.mark
                )
        elif isinstance(event, yaml.AliasEvent):
            self._alias(event)

    def _alias(self, event: Any) -> None:
        m = event.start_mark
        name = event.anchor
        if any(o.anchor == name for o in self.stack):
            raise YamlProblem(
                m.line,
                m.column,
                f"alias *{name} refers to the value that contains it (a recursive structure); "
                "remove it",
            )
        target = self.anchors.get(name)
        if target is None:
            raise YamlProblem(
                m.line, m.column, f"alias *{name} has no anchor &{name} before it; define it first"
            )
        self._count(target.size, m, f"alias *{name}")
        self._depth(target.height, m)
        path = self._here(m)
        n = len(target.path)
        for p, mark in self.marks[target.marks]:
            self.marks.append(((*path, *p[n:]), mark))
        value = copy.deepcopy(target.value)
        self._place(value)
        if self.stack:
            self.stack[-1].height = max(self.stack[-1].height, target.height + 1)


def _reader_problem(exc: yaml.reader.ReaderError, text: str) -> YamlProblem:
    position = exc.position
    if _LOADER is not yaml.SafeLoader:  # libyaml counts bytes of the UTF-8 text
        position = len(text.encode("utf-8")[:position].decode("utf-8", "ignore"))
    before = text[:position]
    line = before.count("\n")
    col = position - (before.rfind("\n") + 1)
    char = exc.character
    code = ord(char) if isinstance(char, str) else int(char)
    return YamlProblem(line, col, f"yaml: character #x{code:04x} is not allowed in YAML text")


def parse_yaml(text: str, file: str) -> tuple[Any, dict[Path_, Mark], Mark | None]:
    """Parse one YAML document: (data, marks by path, the root's mark).

    The root's mark is None when the text holds no document. Raises YamlProblem.
    """
    try:
        size = len(text.encode("utf-8"))
    except UnicodeEncodeError as exc:  # a command-line argument that was not UTF-8
        before = text[: exc.start]
        raise YamlProblem(
            before.count("\n"),
            exc.start - (before.rfind("\n") + 1),
            "yaml: the text is not valid UTF-8; write it in UTF-8",
        ) from None
    if size > MAX_FILE_BYTES:
        raise YamlProblem(
            0, 0, f"the text is {size:,} bytes, over the limit of {MAX_FILE_BYTES:,}; split it"
        )
    builder = _Builder(file)
    root_mark = None
    try:
        for event in yaml.parse(text, Loader=_LOADER):
            if root_mark is None and isinstance(
                event, yaml.ScalarEvent | yaml.MappingStartEvent | yaml.SequenceStartEvent
            ):
                root_mark = builder._mark(event.start_mark)
            builder.feed(event)
    except yaml.reader.ReaderError as exc:
        raise _reader_problem(exc, text) from None
    except yaml.MarkedYAMLError as exc:
        m = exc.problem_mark or exc.context_mark
        problem = " ".join(str(exc.problem or exc.context or "not valid YAML").split())
        if "maximum nesting depth" in problem:  # libyaml's own limit (1000) met first
            problem = f"nesting deeper than {MAX_DEPTH} levels; flatten the data"
        line, col = (m.line, m.column) if m else (0, 0)
        raise YamlProblem(line, col, f"yaml: {problem}") from None
    except yaml.YAMLError as exc:
        raise YamlProblem(0, 0, f"yaml: {' '.join(str(exc).split())}") from None
    if root_mark is None and builder.root is None:
        return None, {}, None
    marks = dict(builder.marks)
    marks[()] = root_mark or Mark(file, 1, 1)
    return builder.root, marks, root_mark


@dataclass
class Located:
    """A plain YAML value plus the Mark of every path inside it."""

    data: Any
    marks: dict[Path_, Mark]


def read_yaml(path: Path) -> Located:
    """Parse one YAML file into a Located mapping; any problem is a SpecError."""
    file = str(path)
    if not path.exists():
        raise SpecError([f"{file}:1:1: (file): no such file; check the path"])
    if path.is_dir():
        raise SpecError([f"{file}:1:1: (file): is a directory; give a .yaml file"])
    if not path.is_file():
        raise SpecError([f"{file}:1:1: (file): not a regular file; give a .yaml file"])
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
        if len(raw) > MAX_FILE_BYTES:
            raise SpecError([f"{file}:1:1: (file): larger than {MAX_FILE_BYTES:,} bytes; split it"])
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = " ".join(str(exc).split())
        raise SpecError([f"{file}:1:1: (file): cannot be read ({reason})"]) from None
    try:
        data, marks, root = parse_yaml(text, file)
    except YamlProblem as exc:
        raise SpecError([f"{file}:{exc.line + 1}:{exc.col + 1}: {exc.text}"]) from None
    if root is None or data is None:
        raise SpecError([f"{file}:1:1: (root): the file is empty; it needs a YAML mapping"])
    if not isinstance(data, dict):
        raise SpecError(
            [f"{root}: (root): expected a mapping of keys to values, got {type(data).__name__}"]
        )
    return Located(data, marks)
