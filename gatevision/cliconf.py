"""Command lines generated from config dataclasses (``tyro``): each field is a flag
(``train_n`` -> ``--train-n``), its docstring the help, its default the default; ``--config
FILE`` (a saved ``.json`` or ``.yaml`` run config) replaces the defaults, and flags given
after it override single fields. A command adds its own non-config flags (``--out`` ...) as
a small dataclass of its own.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Annotated, Any, Callable, TypeVar

T = TypeVar("T")


class ConfigFileError(ValueError):
    """A ``--config`` file that is missing, unreadable or does not fit the config."""


def read_config_file(path: str | Path) -> dict:
    """A saved run config as a dict (JSON, or YAML by suffix)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigFileError(f"--config {str(path)!r} does not exist")
    try:
        text = path.read_text()
        if path.suffix.lower() in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text)
        else:
            data = json.loads(text)
    except (OSError, ValueError) as exc:  # json.JSONDecodeError and yaml.YAMLError are ValueErrors or wrap them
        raise ConfigFileError(f"--config {str(path)!r} is not readable as {path.suffix or 'JSON'}: {exc}") from exc
    except Exception as exc:  # yaml.YAMLError is not a ValueError
        raise ConfigFileError(f"--config {str(path)!r} is not readable: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigFileError(f"--config {str(path)!r} holds a {type(data).__name__}, expected a mapping of fields")
    return data


def resolve_relative(value, config_file: str | Path, *, kind: str = "file"):
    """A relative path read from a saved config, as a path that works from here: a run's
    config names its inputs relative to the folder its command ran in (the pipeline's
    ``distill_config.json`` says ``runs/main/detector/detector.onnx``), so a path that does
    not exist from the current folder is looked up against the config file's folder and each
    folder above it; the first that holds it (a ``kind`` 'file' or 'dir') wins, as an
    absolute path. Anything else (None, absolute, found from here, found nowhere: the
    command's own check then names it) comes back unchanged."""
    if not isinstance(value, str) or not value or Path(value).is_absolute():
        return value
    test = Path.is_dir if kind == "dir" else Path.is_file
    if test(Path(value)):
        return value
    for folder in Path(config_file).resolve().parents:
        if test(folder / value):
            return str(folder / value)
    return value


def resolve_relative_keys(data: dict, config_file: str | Path, keys: dict[str, str], argv=()) -> dict:
    """``data`` with each of ``keys`` (name -> kind, see ``resolve_relative``) resolved; a
    note on stderr names each path it moved. A key whose flag (``--eval-data`` for
    ``eval_data``) is in the command line ``argv`` is left as saved: the flag replaces it."""
    out = dict(data)
    for key, kind in keys.items():
        if key in out and not flag_given(argv, key):
            new = resolve_relative(out[key], config_file, kind=kind)
            if new != out[key]:
                print(f"--config {str(config_file)!r}: {key} {out[key]!r} is not here; using {new!r}", file=sys.stderr)
                out[key] = new
    return out


def flag_given(argv, field: str) -> bool:
    """Whether the command line ``argv`` sets the flag of the config field ``field``
    (``--init-from X`` or ``--init-from=X`` for ``init_from``)."""
    flag = "--" + field.replace("_", "-")
    return any(a == flag or str(a).startswith(flag + "=") for a in argv)


def same_path(saved, value, config_file: str | Path, *, kind: str = "file") -> bool:
    """Whether a path saved in a run's config and the one given now name the same thing
    (the saved one resolved as ``resolve_relative`` does): a resumed run started from
    another folder is the same run."""
    if saved == value:
        return True
    if not (isinstance(saved, str) and isinstance(value, str)):
        return False
    a, b = Path(resolve_relative(saved, config_file, kind=kind)), Path(value)
    return a.exists() and b.exists() and a.resolve() == b.resolve()


def nested_diff(a: dict, b: dict, prefix: str = "") -> list[str]:
    """Dotted names of the fields where two (nested) config dicts differ."""
    out: list[str] = []
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += nested_diff(va, vb, f"{prefix}{k}.")
        elif va != vb:
            out.append(f"{prefix}{k}")
    return out


def config_from_dict(cls: type[T], data: dict) -> T:
    """``cls(**data)`` for a (possibly nested) frozen dataclass: nested dataclass fields from
    dicts, lists to tuples where the field is a tuple; unknown keys are an error naming them."""
    hints = _resolved_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigFileError(f"{cls.__name__} has no field(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}")
    kwargs = {key: _convert(hints.get(key), value) for key, value in data.items()}
    return cls(**kwargs)


def _convert(kind, value):
    """A JSON value back into the type a field declares: dataclasses (also inside Optional,
    tuples and tuples of dataclasses) from dicts, tuples from lists."""
    import typing

    if kind is None:
        return _tuplify(value)
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        members = [a for a in args if a is not type(None)]
        if value is None:
            return None
        for member in members:  # the first member the value's shape fits
            if isinstance(value, dict) and dataclasses.is_dataclass(member):
                return config_from_dict(member, value)
            if isinstance(value, list) and (member is tuple or typing.get_origin(member) is tuple):
                return _convert(member, value)
        return _tuplify(value)
    if isinstance(value, dict) and dataclasses.is_dataclass(kind):
        return config_from_dict(kind, value)
    if isinstance(value, list) and (kind is tuple or origin is tuple):
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v) for v in value)
        if args and len(args) == len(value):
            return tuple(_convert(a, v) for a, v in zip(args, value))
        return _tuplify(value)
    return _tuplify(value) if isinstance(value, list) else value


def _tuplify(value):
    """JSON lists back to the tuples they were (nested ones too)."""
    return tuple(_tuplify(v) for v in value) if isinstance(value, list) else value


def _resolved_hints(cls) -> dict:
    import typing

    try:
        return typing.get_type_hints(cls)
    except Exception:  # an unresolvable annotation: no nested conversion for it
        return {}


def parse(cls: type[T], command: type, argv: list[str] | None, *, prog: str, description: str,
          load: Callable[[dict], Any] | None = None) -> tuple[T, Any]:
    """Parse ``argv`` into (config, command options). ``command`` is a dataclass of the
    command's own flags; the config's fields are flags at the top level. ``--config FILE``
    is read first (``load`` turns its dict into a config; default: ``config_from_dict``)."""
    import tyro

    argv = list(sys.argv[1:] if argv is None else argv)
    base = cls()
    if "--config" in argv:
        i = argv.index("--config")
        if i + 1 >= len(argv):
            raise ConfigFileError("--config needs a file (a saved run config, .json or .yaml)")
        data = read_config_file(argv[i + 1])
        base = (load or (lambda d: config_from_dict(cls, d)))(data)
        del argv[i:i + 2]

    config_help = ("a saved run config (.json or .yaml, e.g. a run folder's config file): its values replace the "
                   "defaults below; flags given with it override single fields")
    _Args = dataclasses.make_dataclass("_Args", [
        ("opts", Annotated[command, tyro.conf.arg(name="")]),
        ("cfg", Annotated[cls, tyro.conf.arg(name="")]),
        ("config", Annotated[str | None, tyro.conf.arg(help=config_help, metavar="FILE")], dataclasses.field(default=None)),
    ], frozen=True)
    parsed = tyro.cli(_Args, args=argv, default=_Args(opts=command(), cfg=base), prog=prog, description=description,
                      config=(tyro.conf.FlagCreatePairsOff,))
    return parsed.cfg, parsed.opts


# --- the argparse commands (datagen, train-yolo, nav train/distill/experiment) ------------------
# Their hand-written flags are documented and kept; every config field they do not cover
# gets a generated flag (its dotted path: ``--camera.near``, ``--env.sensor-noise``) with
# the field's docstring as help, and ``--config FILE`` loads a saved run config as the base
# that the flags then override.

FIELD_DEST = "cfg:"
"""Prefix of the argparse ``dest`` of a generated field flag (never a valid identifier, so
it cannot collide with a hand-written flag's)."""

CONFIG_HELP = ("a saved run config (.json or .yaml; e.g. the run folder's config file): its values replace the "
               "defaults, and the flags given with it override single fields")


def config_path(argv: list[str]) -> str | None:
    """The value of ``--config FILE`` (or ``--config=FILE``) in ``argv``, if any."""
    import argparse

    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--config", default=None)
    known, _ = pre.parse_known_args(argv)
    return known.config


def field_docs(cls) -> dict[str, str]:
    """A dataclass's attribute docstrings (the string literal under each field), one line each."""
    import ast
    import inspect
    import textwrap

    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for a, b in zip(body, body[1:]):
            if (isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name) and isinstance(b, ast.Expr)
                    and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str)):
                docs[a.target.id] = " ".join(b.value.value.split())
    return docs


def config_leaves(cls, base, prefix: str = "") -> list[tuple[str, Any, Any, str]]:
    """(dotted name, type, value in ``base``, docstring) of every leaf field of a nested config."""
    hints, docs = _resolved_hints(cls), field_docs(cls)
    out = []
    for f in dataclasses.fields(cls):
        kind, value = hints.get(f.name, f.type), getattr(base, f.name)
        if dataclasses.is_dataclass(kind) and dataclasses.is_dataclass(value):
            out += config_leaves(kind, value, f"{prefix}{f.name}.")
        else:
            out.append((prefix + f.name, kind, value, docs.get(f.name, "")))
    return out


def _parse_bool(text: str) -> bool:
    lowered = text.lower()
    if lowered in ("1", "true", "yes", "on"):
        return True
    if lowered in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"expected true or false, got {text!r}")


def _none_or(parse):
    def convert(text: str):
        return None if text.lower() in ("none", "null") else parse(text)
    convert.__name__ = getattr(parse, "__name__", "value")
    return convert


def _flag_spec(kind) -> dict | None:
    """argparse keywords for a field type; None for types a flag cannot express (set those
    through ``--config FILE``)."""
    import typing

    optional = False
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        members = [a for a in args if a is not type(None)]
        if len(members) != 1:
            return None
        optional, kind = True, members[0]
        origin, args = typing.get_origin(kind), typing.get_args(kind)
    scalars = {int: int, float: float, str: str, bool: _parse_bool}
    if kind in scalars:
        parse = scalars[kind]
        if kind is bool:  # `--flag` alone means true; `--flag false` still reads
            return {"type": _none_or(parse) if optional else parse, "nargs": "?", "const": True,
                    "metavar": "{true,false}"}
        return {"type": _none_or(parse) if optional else parse, "metavar": kind.__name__.upper()}
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis and args[0] in scalars:
            parse = scalars[args[0]]
            return {"type": _none_or(parse) if optional else parse, "nargs": "*", "metavar": args[0].__name__.upper(),
                    **({"optional_tuple": True} if optional else {})}
        if args and all(a in scalars for a in args) and len(set(args)) == 1:
            return {"type": scalars[args[0]], "nargs": len(args), "metavar": args[0].__name__.upper()}
    return None


def add_config_flags(parser, cls, base, *, skip: tuple[str, ...] = (), title: str | None = None) -> None:
    """One flag per leaf field of ``cls`` that no flag of ``parser`` covers yet (and not in
    ``skip``): ``--dotted.name`` with the field's docstring and ``base``'s value as help.
    Only flags given on the command line are applied (``apply_config_flags``)."""
    import argparse

    leaves = config_leaves(cls, base)
    file_only = [d for d, kind, _, _ in leaves if _flag_spec(kind) is None]
    group = parser.add_argument_group(
        title or f"{cls.__name__} fields",
        "every other config field (nested ones by their dotted path); a tuple field takes its values "
        "space-separated" + (f"; set through --config only: {', '.join(file_only)}" if file_only else ""))
    for dotted, kind, value, doc in leaves:
        option = "--" + dotted.replace("_", "-")
        if dotted in skip or option in parser._option_string_actions:
            continue
        spec = _flag_spec(kind)
        if spec is None:
            continue
        if spec.pop("optional_tuple", False):
            doc += " ('none': None)"
        shown = json.dumps(value) if isinstance(value, (tuple, list, bool)) or value is None else value
        text = f"{doc} (default: {shown})" if doc else f"(default: {shown})"
        group.add_argument(option, dest=FIELD_DEST + dotted, default=argparse.SUPPRESS, help=text.replace("%", "%%"),
                           **spec)


def apply_config_flags(cfg: T, args) -> T:
    """``cfg`` with the generated field flags found in ``args`` (an argparse Namespace) set."""
    values = {k[len(FIELD_DEST):]: v for k, v in vars(args).items() if k.startswith(FIELD_DEST)}
    return set_fields(cfg, values) if values else cfg


def set_fields(cfg: T, values: dict[str, Any]) -> T:
    """``cfg`` with (dotted name -> value) fields replaced, nested configs rebuilt; values are
    converted to the field's type (lists to tuples, 'none' to None for optional tuples), and
    the configs' own checks run on the result."""
    hints = _resolved_hints(type(cfg))
    direct, nested = {}, {}
    for dotted, value in values.items():
        head, _, rest = dotted.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            if isinstance(value, list) and value and all(v is None for v in value):
                value = None  # an optional tuple given as 'none'
            elif isinstance(value, list) and any(v is None for v in value):
                raise ValueError(f"--{dotted.replace('_', '-')}: 'none' stands alone (None), not among values: {value}")
            direct[head] = _convert(hints.get(head), value)
    for head, sub in nested.items():
        direct[head] = set_fields(getattr(cfg, head), sub)
    return dataclasses.replace(cfg, **direct)


def given_dests(parser, argv: list[str]) -> set[str]:
    """The ``dest`` of every flag given in ``argv`` (a copy of ``parser`` whose defaults are
    all suppressed parses it), so a hand-written flag overrides a ``--config`` file only when
    it is given."""
    import argparse
    import copy

    quiet = copy.deepcopy(parser)
    for action in quiet._actions:
        action.default = argparse.SUPPRESS
    quiet.set_defaults(**{k: argparse.SUPPRESS for k in quiet._defaults})
    return set(vars(quiet.parse_args(argv)))
