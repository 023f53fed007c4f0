"""Reading what a run folder, a grid file or a command line holds without running any code it carries.

Run folders travel: a colleague's results, a downloaded model, a grid on shared storage. Everything the tools read
from them is parsed as data:

* **YAML** (``config.yml``, ``args.yml``, ``-conf`` and grid files): :func:`load_yaml` builds plain YAML types,
  plus the two Python tags rl_zoo3 writes (``!!python/object/apply:collections.OrderedDict`` and
  ``!!python/tuple``) and ``!!python/name:`` for the classes of :data:`SAFE_NAMES`. Any other tag is an error
  naming it (yaml's full loader would import and call whatever the tag names); so is a file past the bounds
  :data:`MAX_YAML_BYTES`, :data:`MAX_YAML_VALUES` (aliases expanded) and :data:`MAX_YAML_DEPTH`.
* **Values** (``-params``, ``--env-kwargs``, a ``policy_kwargs`` string in a config): :func:`parse_literal` reads
  numbers, strings, ``True``/``False``/``None``, lists, tuples, sets, dicts, ``dict(key=value)``,
  ``float('inf')`` and the names of :data:`SAFE_NAMES` (``nn.ReLU``, ``th.optim.AdamW``, ...). rl_zoo3 would
  ``eval`` them.
* **Pickles** (a checkpoint's replay buffer and RNG state, a run's ``vecnormalize.pkl``): :func:`load_pickle`
  unpickles only the classes and functions of :data:`PICKLE_ALLOWED` (NumPy arrays and generators, gymnasium spaces,
  torch devices and tensors, VecNormalize's statistics) and the replay buffers of :func:`sb3_core.save_util.replay_buffer_classes` (SB3's and this package's); a pickle
  that names anything else is refused before it runs.
* **Model zips**: :func:`sb3_core.save_util.safe_custom_objects` stands in for every pickled entry.

Resume files (replay buffers, RNG states) are still pickles in format: keep resuming only runs you made.
"""

from __future__ import annotations

import ast
import collections
import io
import os
import pickle
from collections.abc import Callable
from typing import Any

import yaml


class UnsafeFileError(ValueError):
    """A file or value holds something other than data (code, or an object the safe readers do not build)."""


def _safe_names() -> dict[str, Any]:
    import torch as th
    from torch import nn

    activations = ("ReLU", "ELU", "Tanh", "Sigmoid", "LeakyReLU", "SiLU", "GELU", "Mish", "Softplus", "Identity")
    optimizers = ("Adam", "AdamW", "RMSprop", "SGD")
    names: dict[str, Any] = {}
    for name in activations:
        for prefix in ("nn", "th.nn", "torch.nn"):
            names[f"{prefix}.{name}"] = getattr(nn, name)
    for name in optimizers:
        for prefix in ("th.optim", "torch.optim", "optim"):
            names[f"{prefix}.{name}"] = getattr(th.optim, name)
    return names


#: The names :func:`parse_literal` and ``!!python/name:`` accept, and the classes they stand for: activation
#: functions (``nn.ReLU``, ``th.nn.ELU``, ...) and optimizers (``th.optim.Adam``, ...).
SAFE_NAMES: dict[str, Any] = _safe_names()
_BY_QUALNAME = {f"{obj.__module__}.{obj.__qualname__}": obj for obj in SAFE_NAMES.values()}
_SHORT_NAMES = sorted({name for name in SAFE_NAMES if name.startswith(("nn.", "th.optim."))})


# ---------------------------------------------------------------------------------------------------- values
def parse_literal(text: str) -> Any:
    """The value ``text`` writes, read as data: never evaluated.

    :param text: e.g. ``0.99``, ``"'joint'"``, ``[256, 256]``, ``dict(net_arch=[64], activation_fn=nn.ReLU)``.
    :raises UnsafeFileError: ``text`` is not such a literal (one line saying what is accepted).
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as e:
        raise UnsafeFileError(f"{text!r} is not a Python literal ({e.msg}); {_ACCEPTED}") from None
    return _build(tree.body, text)


_ACCEPTED = (
    "accepted are numbers, strings (text needs quotes), True/False/None, lists, tuples, dicts, "
    f"dict(key=value), float('inf') and the names {', '.join(_SHORT_NAMES)}"
)


def _build(node: ast.AST, text: str) -> Any:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        operand = _build(node.operand, text)
        if isinstance(operand, (int, float, complex)) and not isinstance(operand, bool):
            return -operand if isinstance(node.op, ast.USub) else operand
    elif isinstance(node, (ast.List, ast.Tuple, ast.Set)):
        items = [_build(item, text) for item in node.elts]
        return {ast.List: list, ast.Tuple: tuple, ast.Set: set}[type(node)](items)
    elif isinstance(node, ast.Dict) and all(key is not None for key in node.keys):
        return {_build(k, text): _build(v, text) for k, v in zip(node.keys, node.values) if k is not None}
    elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
        if node.func.id == "dict" and not node.args and all(k.arg is not None for k in node.keywords):
            return {k.arg: _build(k.value, text) for k in node.keywords}
        if (
            node.func.id == "float"
            and len(node.args) == 1
            and not node.keywords
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, (str, float))
            and str(node.args[0].value).strip().lower() in ("inf", "-inf", "+inf", "nan")
        ):
            return float(node.args[0].value)
    elif isinstance(node, (ast.Name, ast.Attribute)):
        name = ast.unparse(node)
        if name in SAFE_NAMES:
            return SAFE_NAMES[name]
    part = ast.unparse(node)
    where = "" if part == text.strip() else f" in {text!r}"
    raise UnsafeFileError(f"{part!r}{where} is not a literal value; {_ACCEPTED}")


def parse_key_values(items: list[str], option: str = "-params") -> dict[str, Any]:
    """``key:value`` words (``-params``, ``--env-kwargs``) as a mapping, each value read by :func:`parse_literal`.

    :param items: the words after ``option``.
    :param option: the option, for the message.
    :raises UnsafeFileError: a word that is not ``key:value``, or whose value is not a literal (one line).
    """
    mapping: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition(":")
        if not sep or not key:
            raise UnsafeFileError(f"{option} {item}: expected key:value")
        try:
            mapping[key] = parse_literal(value)
        except UnsafeFileError as e:
            raise UnsafeFileError(f"{option} {item}: {e}; e.g. {key}:\"'text'\"") from None
    return mapping


# ---------------------------------------------------------------------------------------------------- YAML
#: The largest YAML file the tools read: a config, ``args.yml`` or grid is a few KiB.
MAX_YAML_BYTES = 4 * 2**20
#: The most values (scalars, lists, mappings) a YAML document may hold with its aliases expanded: an alias of an
#: alias of ... (a "billion laughs" file of a few lines) would otherwise expand to billions of values in whatever
#: walks the data (copying, printing, writing ``config.yml``).
MAX_YAML_VALUES = 100_000
#: The deepest nesting a YAML document may have (the readers walk it recursively).
MAX_YAML_DEPTH = 100


class RunFileLoader(yaml.SafeLoader):
    """yaml's safe loader plus the tags rl_zoo3 writes into ``config.yml``/``args.yml`` (see the module), and no
    collection nested deeper than :data:`MAX_YAML_DEPTH` as written (its aliases: :func:`load_yaml`)."""

    _depth = 0

    def increase_flow_level(self) -> None:
        # yaml's scanner looks ahead to the end of a flow collection at each level: on `[[[[...` of a few MB that
        # is hours, before the composer sees the first level.
        if self.flow_level >= MAX_YAML_DEPTH:
            raise _NestedTooDeep
        super().increase_flow_level()

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        # The composer recurses per level (block collections: `- - - - ...`): stop before Python's stack does.
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _NestedTooDeep
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


class _NestedTooDeep(Exception):
    """Raised by :class:`RunFileLoader`'s scanner past :data:`MAX_YAML_DEPTH` levels."""


def _ordered_dict(loader: RunFileLoader, node: yaml.Node) -> collections.OrderedDict:
    # yaml.dump writes an OrderedDict as `!!python/object/apply:collections.OrderedDict` over [[[key, value], ...]].
    if isinstance(node, yaml.SequenceNode):
        args = loader.construct_sequence(node, deep=True)
    elif isinstance(node, yaml.MappingNode):
        args = loader.construct_mapping(node, deep=True).get("args", [])
    else:
        args = []
    pairs = args[0] if args else []
    try:
        return collections.OrderedDict((key, value) for key, value in pairs)
    except (TypeError, ValueError):
        raise yaml.constructor.ConstructorError(
            None, None, "an OrderedDict of malformed pairs", node.start_mark
        ) from None


def _python_tuple(loader: RunFileLoader, node: yaml.Node) -> tuple:
    return tuple(loader.construct_sequence(node, deep=True))


def _python_name(loader: RunFileLoader, suffix: str, node: yaml.Node) -> Any:
    if suffix in _BY_QUALNAME:
        return _BY_QUALNAME[suffix]
    raise yaml.constructor.ConstructorError(
        None,
        None,
        f"!!python/name:{suffix} is not one of the names a run file may hold ({', '.join(_SHORT_NAMES)})",
        node.start_mark,
    )


RunFileLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)
RunFileLoader.add_constructor("tag:yaml.org,2002:python/tuple", _python_tuple)
RunFileLoader.add_multi_constructor("tag:yaml.org,2002:python/name:", _python_name)


def load_yaml(source: str | os.PathLike | io.TextIOBase) -> Any:
    """Read a YAML file (a path or an open file) as data, see the module docstring; bounded: at most
    :data:`MAX_YAML_BYTES`, :data:`MAX_YAML_VALUES` values with aliases expanded, :data:`MAX_YAML_DEPTH` levels.

    :raises UnsafeFileError: it holds a tag that would build anything else, or is past a bound (one line naming the
        file and what was refused).
    :raises OSError: it cannot be read; ``yaml.YAMLError``: it is not YAML.
    """
    if isinstance(source, (str, os.PathLike)):
        name = str(source)
        with open(source, "rb") as f:  # read to the bound only: a FIFO or /dev/zero never ends
            text: str | bytes = f.read(MAX_YAML_BYTES + 1)
    else:
        name, text = getattr(source, "name", "<stream>"), source.read(MAX_YAML_BYTES + 1)
    if len(text) > MAX_YAML_BYTES:
        raise UnsafeFileError(
            f"{name}: larger than {MAX_YAML_BYTES // 2**20} MiB; a config or run file is a few KiB, refusing to read it"
        )
    loader = RunFileLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:  # an empty file
            return None
        _check_expansion(node, name)
        return loader.construct_document(node)
    except _NestedTooDeep:
        raise _too_deep(name) from None
    except yaml.constructor.ConstructorError as e:
        mark = e.problem_mark or e.context_mark
        at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        raise UnsafeFileError(
            f"{name}{at}: {e.problem}; run files are read as data only: plain YAML, rl_zoo3's OrderedDict and tuples"
        ) from None
    finally:
        loader.dispose()


def load_yaml_file(path: str | os.PathLike, label: str, error: Callable[[str], Exception]) -> Any:
    """:func:`load_yaml` of a file the user named, each failure as one line: ``error("{label} {path}: ...")``.

    :param path: the file.
    :param label: how the message names it, before its path (``"config file"``, ``"--grid"``).
    :param error: the exception class the caller's command reports in one line (``ConfigError``, ``SweepError``).
    """
    try:
        return load_yaml(path)
    except OSError as e:
        raise error(f"{label} {path}: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise error(f"{label} {path} is not valid YAML: {' '.join(str(e).split())}") from None
    except UnsafeFileError as e:  # its message starts with the path
        raise error(f"{label} {e}") from None


def _too_deep(name: str) -> UnsafeFileError:
    return UnsafeFileError(f"{name}: nested deeper than {MAX_YAML_DEPTH} levels; refusing to read it")


def _check_expansion(root: yaml.Node, name: str) -> None:
    """Refuse a document that, with its aliases expanded, holds more than :data:`MAX_YAML_VALUES` values or nests
    deeper than :data:`MAX_YAML_DEPTH` levels, or that holds itself. Each node is walked once, the expansion
    counted (``size`` and ``height`` of a node shared by aliases are computed once and added where it is used)."""
    size: dict[int, int] = {}  # node id -> values in it, aliases expanded
    height: dict[int, int] = {}  # node id -> levels in it, aliases expanded
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]  # depth-first, without recursion: (node, children done)
    while stack:
        node, children_done = stack.pop()
        children = _children(node)
        if children_done:
            on_path.discard(id(node))
            size[id(node)] = 1 + sum(size[id(child)] for child in children)
            height[id(node)] = 1 + max((height[id(child)] for child in children), default=0)
            if size[id(node)] > MAX_YAML_VALUES:
                raise UnsafeFileError(
                    f"{name}: more than {MAX_YAML_VALUES:,} values once its aliases are expanded (an alias bomb?); "
                    "refusing to read it"
                )
            if height[id(node)] > MAX_YAML_DEPTH:
                raise _too_deep(name)
        elif id(node) not in size:
            on_path.add(id(node))
            stack.append((node, True))
            for child in children:
                if id(child) in on_path:
                    raise UnsafeFileError(f"{name}: an alias refers to a value that holds it; refusing to read it")
                if id(child) not in size:
                    stack.append((child, False))


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [item for pair in node.value for item in pair]
    return []


# ---------------------------------------------------------------------------------------------------- pickles
#: What a run's replay buffer, RNG state and normalization statistics pickles may name: data containers and their
#: rebuild helpers, none of which runs code it is given.
PICKLE_ALLOWED = frozenset(
    {
        ("builtins", "slice"),
        ("builtins", "set"),
        ("builtins", "frozenset"),
        ("builtins", "complex"),
        ("collections", "OrderedDict"),
        ("collections", "deque"),
        ("numpy", "ndarray"),
        ("numpy", "dtype"),
        ("numpy.core.multiarray", "_reconstruct"),
        ("numpy.core.multiarray", "scalar"),
        ("numpy.core.numeric", "_frombuffer"),
        ("numpy._core.multiarray", "_reconstruct"),
        ("numpy._core.multiarray", "scalar"),
        ("numpy._core.numeric", "_frombuffer"),
        ("numpy.random._pickle", "__bit_generator_ctor"),
        ("numpy.random._pickle", "__generator_ctor"),
        ("numpy.random._pickle", "__randomstate_ctor"),
        ("gymnasium.spaces.box", "Box"),
        ("gymnasium.spaces.dict", "Dict"),
        ("gymnasium.spaces.discrete", "Discrete"),
        ("torch", "device"),
        ("torch._utils", "_rebuild_tensor_v2"),
        # VecNormalize's statistics (rl_zoo3's vecnormalize.pkl): its __setstate__ only restores the attributes.
        ("stable_baselines3.common.vec_env.vec_normalize", "VecNormalize"),
        ("stable_baselines3.common.running_mean_std", "RunningMeanStd"),
    }
)


def _allowed_in_pickles(module: str, name: str) -> bool:
    """Whether a pickle may name ``module.name``: :data:`PICKLE_ALLOWED` or a replay buffer class of
    :func:`sb3_core.save_util.replay_buffer_classes` (the one list, shared with the model zip loader)."""
    if (module, name) in PICKLE_ALLOWED:
        return True
    from sb3_core.save_util import replay_buffer_classes

    return any((cls.__module__, cls.__name__) == (module, name) for cls in replay_buffer_classes())


class _AllowListUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if _allowed_in_pickles(module, name):
            return super().find_class(module, name)
        raise UnsafeFileError(f"{module}.{name}")


def load_pickle(path: str | os.PathLike, what: str = "file") -> Any:
    """Unpickle ``path`` allowing only :data:`PICKLE_ALLOWED`.

    :param path: a replay buffer or RNG state pickle.
    :param what: what the file is, for the error message.
    :raises UnsafeFileError: the pickle names another class or function (nothing of it ran).
    """
    with open(path, "rb") as f:
        try:
            return _AllowListUnpickler(f).load()
        except UnsafeFileError as e:
            raise UnsafeFileError(
                f"{path}: this {what} names {e}, which a replay buffer, RNG state or VecNormalize never holds; "
                "refusing to unpickle it (resume only from runs you made)"
            ) from None
        except (pickle.UnpicklingError, EOFError, ValueError, TypeError, IndexError, KeyError, AttributeError) as e:
            # Not a pickle at all (another file put in its place, a truncated one): what the unpickler stumbled on.
            raise UnsafeFileError(
                f"{path}: not a {what} pickle ({type(e).__name__}: {e}); cannot resume from it"
            ) from None
