"""A faster ``__init__`` for the decision core's frozen, slotted dataclasses (pure).

``@dataclass(frozen=True)`` writes every field with ``object.__setattr__(self, name, value)`` (a
global, an attribute and a generic call per field: ~0.35 us a field in CPython 3.11).  ``decide()``
builds ~10 such objects per call (a ``TargetAssessment`` of 14 fields per target, the ``Decision``,
its memory), ~10 % of a KEEP cycle.  :func:`fast_frozen_init` replaces the generated ``__init__`` of
a ``frozen=True, slots=True`` dataclass with one that calls each slot's own descriptor setter from a
closure - what ``object.__setattr__`` ends up calling for a slot - with the same parameters (names,
order, defaults, ``default_factory``), so the same objects, the same errors for missing or extra
arguments.  Anything it does not cover (no slots, ``__post_init__``, ``InitVar``, keyword-only or
``init=False`` fields) is left as the dataclass made it.  Tested against the generated ``__init__``
(``tests/decision/test_decision_overhead.py``).
"""

from __future__ import annotations

import dataclasses

__all__ = ["fast_frozen_init"]

#: the default of a default_factory field, "make one" (the dataclass's own marker: the same signature)
_FACTORY = getattr(dataclasses, "_HAS_DEFAULT_FACTORY", object())


def fast_frozen_init(cls):
    """Class decorator (apply after ``@dataclass(frozen=True, slots=True)``); returns ``cls``."""
    params = getattr(cls, "__dataclass_params__", None)
    fields = dataclasses.fields(cls) if params is not None else ()
    if (params is None or not params.frozen or "__slots__" not in cls.__dict__ or hasattr(cls, "__post_init__")
            or any(not f.init or f.kw_only or f._field_type is not dataclasses._FIELD for f in fields)):
        return cls
    env: dict = {"_FACTORY": _FACTORY}
    args, body = [], []
    for i, f in enumerate(fields):
        env[f"_set{i}"] = cls.__dict__[f.name].__set__            # the slot's member descriptor
        if f.default is not dataclasses.MISSING:
            env[f"_dflt{i}"] = f.default
            args.append(f"{f.name}=_dflt{i}")
            body.append(f"    _set{i}(self, {f.name})")
        elif f.default_factory is not dataclasses.MISSING:
            env[f"_fact{i}"] = f.default_factory
            args.append(f"{f.name}=_FACTORY")
            body.append(f"    _set{i}(self, _fact{i}() if {f.name} is _FACTORY else {f.name})")
        else:
            args.append(f.name)
            body.append(f"    _set{i}(self, {f.name})")
    names = ", ".join(env)
    src = (f"def _make({names}):\n"
           f"  def __init__(self{''.join(', ' + a for a in args)}):\n"
           + "\n".join("  " + b for b in body or ["    pass"]) + "\n"
           f"  return __init__\n")
    ns: dict = {}
    exec(src, {}, ns)       # noqa: S102 - source built here from the dataclass's own field names
    init = ns["_make"](**env)
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__module__ = cls.__module__
    init.__doc__ = cls.__init__.__doc__
    init.__annotations__ = dict(getattr(cls.__init__, "__annotations__", {}))
    init.__dataclass_init__ = cls.__init__      # the generated one (tests compare the two)
    cls.__init__ = init
    return cls
