"""A constructor's signature with its annotations resolved, and whether a value fits an annotation: the type
checker under :func:`sb3_core.zoo.hyperparams.check_hyperparams`. Only what can be decided is rejected; unknown
annotations accept any value."""

from __future__ import annotations

import collections.abc
import inspect
import types
import typing
from typing import Any


def init_signature(cls: type[Any]) -> inspect.Signature:
    """The signature of ``cls.__init__`` (with ``self``): what the class itself declares, not what ``cls(...)``
    accepts through a metaclass or ``__new__``."""
    return inspect.signature(cls.__init__)


def init_parameters(cls: type[Any]) -> dict[str, inspect.Parameter]:
    """The constructor's parameters with resolved annotations. A ``**kwargs`` that a subclass passes on to its base
    (``RADSAC`` to SB3's ``SAC``) is replaced by the base's parameters, so its keys are still checked.

    :param cls: the class, e.g. ``CoReSAC`` or a policy class.
    :return: parameter name -> parameter (``self`` left out), its annotation resolved where it can be.
    """
    own = _own_init_parameters(cls)
    if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in own.values()):
        return own
    for base in cls.__mro__[1:]:
        if "__init__" in vars(base) and base is not object:
            inherited = init_parameters(base)
            own = {name: p for name, p in own.items() if p.kind is not inspect.Parameter.VAR_KEYWORD}
            return {**inherited, **own}
    return own


def _own_init_parameters(cls: type[Any]) -> dict[str, inspect.Parameter]:
    signature = init_signature(cls)
    try:
        hints = typing.get_type_hints(cls.__init__)
    except Exception:
        # One unresolvable name (e.g. a type imported only for checkers) fails get_type_hints for the whole
        # signature, which would leave every annotation a string and skip every check: resolve them one by one.
        hints = _annotations_one_by_one(cls.__init__)
    return {
        name: p.replace(annotation=hints.get(name, p.annotation))
        for name, p in signature.parameters.items()
        if name != "self"
    }


def _annotations_one_by_one(function: Any) -> dict[str, Any]:
    """The annotations of ``function`` that resolve in its module; the others are left out (unchecked)."""
    namespace = dict(getattr(function, "__globals__", {}))
    hints = {}
    for name, annotation in getattr(function, "__annotations__", {}).items():
        # typing's own resolution, one annotation at a time (of the installed class's signature, never a file's).
        def single() -> None: ...

        single.__annotations__ = {name: annotation}
        try:
            hints[name] = typing.get_type_hints(single, globalns=namespace)[name]
        except Exception:
            continue
    return hints


def matches_annotation(value: Any, annotation: Any) -> bool | None:
    """``True``/``False`` when the value does or does not fit the annotation, ``None`` when it cannot be told.

    :param value: a value as YAML reads it (a list stands for a tuple, a name for a class).
    :param annotation: a resolved annotation, from :func:`init_parameters`.
    """
    if annotation is inspect.Parameter.empty or annotation is Any:
        return None
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        results = [matches_annotation(value, arg) for arg in args]
        if any(r is True for r in results):
            return True
        return None if any(r is None for r in results) else False
    if annotation is type(None):
        return value is None
    if annotation is bool:
        return isinstance(value, bool)
    if annotation is int:
        return is_int(value)
    if annotation is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if annotation is str:
        return isinstance(value, str)
    if origin is tuple or annotation is tuple:
        if not isinstance(value, (list, tuple)):
            return False
        if args and Ellipsis not in args:
            if len(args) != len(value):
                return False
            results = [matches_annotation(v, a) for v, a in zip(value, args)]
            return False if any(r is False for r in results) else True
        return True
    if origin in (list, collections.abc.Sequence) or annotation is list:
        return isinstance(value, (list, tuple))
    if origin is dict or annotation is dict:
        return isinstance(value, dict)
    if origin is type:
        return isinstance(value, (str, type))
    if origin is collections.abc.Callable:
        return callable(value)
    return None


def type_name(annotation: Any) -> str:
    """How an error line names an annotation: a class by its name, anything else without ``typing.``."""
    if isinstance(annotation, type):
        return annotation.__name__
    return str(annotation).replace("typing.", "")


def is_int(value: Any) -> typing.TypeGuard[int]:
    """Whether ``value`` fits an ``int`` annotation: an integer, not a bool."""
    return isinstance(value, int) and not isinstance(value, bool)
