"""A task's compiled functions checked before anything compiles them, compiled or interpreted.

numba reports a task's mistakes, where it reports them, at the step's first compile and inside
the step's own code (``quadenv/sim/kernel.py``): a helper left uncompiled, or a global it cannot
type, is a ``NameError`` or ``TypingError`` located there; an observation function that writes
more entries than it declares writes past its row (the step runs without bounds checks), which
nothing reports. :func:`check_task` runs before the step is built (``QuadBatch`` calls it once per
task class and process) and raises ``TaskError`` naming the task's function, its file and line,
and the sizes, for:

* a function of the task's, or a helper it calls, that is not compiled (no ``@njit``);
* a global one of them reads that numba cannot type (a dict, a list, a set, an object), where a
  tuple, a number or an array would do;
* reward terms that are not the declared ones: ``evaluate`` returns another number of terms than
  ``reward_terms`` names;
* an observation function that writes more or fewer entries than the task declares, or returns
  another count.

The first two are read from the functions' code (every global each one loads, in the task's own
modules: quadenv's building blocks are tested apart); the last two by running ``begin``,
``evaluate`` and ``observe`` as plain Python on one env's copy of the batch's rows, with a
sentinel after the declared observation.
"""

from __future__ import annotations

import dis
import types

import numpy as np

from quadenv.sim.conventions import STATE_SIZE
from quadenv.sim.rows import CONF, IROW, ROW, ROW_LAYOUT, RUNNING

# modules whose functions numba compiles itself (np.clip, math.sqrt ...) or that are quadenv's own
_LIBRARIES = ("numpy", "numba", "math", "cmath", "builtins", "llvmlite", "operator", "quadenv.")
_PROBE_PAD = 8  # sentinel entries after the declared observation
_CHECKED: set[type] = set()


class TaskError(ValueError):
    """A mistake in a task's compiled functions (the message names the function and its line)."""


def check_task(task, fbuf, ibuf, goals, fconf, obs, fixed_episode) -> None:
    """Check the compiled functions of ``task``'s class (once per class and process) on the
    batch's arrays (not changed: one env's rows are copied); ``TaskError`` if one is wrong."""
    cls = type(task)
    if cls in _CHECKED:
        return
    for role, function in cls.kernel._asdict().items():
        _check_code(cls, role, function, set())
    _probe(task, fbuf, ibuf, goals, fconf, fixed_episode)
    _CHECKED.add(cls)


# ------------------------------------------------------------------------------------------------
# What the code reads


def _compiled(value) -> bool:
    return getattr(value, "py_func", None) is not None or getattr(value, "__quadenv_njit__", False)


def _python(function):
    return getattr(function, "py_func", function)


def _where(function) -> str:
    code = _python(function).__code__
    return f"{code.co_filename}:{code.co_firstlineno}"


def _own(value) -> bool:
    """Whether a function or module is the task author's (not a library's or quadenv's)."""
    name = getattr(value, "__module__", None) if not isinstance(value, types.ModuleType) else None
    name = value.__name__ if isinstance(value, types.ModuleType) else name
    return name is not None and not (name + ".").startswith(_LIBRARIES) and name != "quadenv"


def _loads(function):
    """(name, value, line) of every global the function's code reads, attributes of the modules
    it reads included (``blocks.observe_body``), in its nested code too."""
    python = _python(function)
    namespace = python.__globals__
    builtins = namespace.get("__builtins__", {})
    builtins = builtins if isinstance(builtins, dict) else vars(builtins)
    codes = [python.__code__]
    while codes:
        code = codes.pop()
        codes += [c for c in code.co_consts if isinstance(c, types.CodeType)]
        module, line = None, code.co_firstlineno
        for instruction in dis.get_instructions(code):
            line = _line(instruction) or line
            if instruction.opname in ("LOAD_GLOBAL", "LOAD_NAME"):
                name = instruction.argval
                if name in namespace:
                    value = namespace[name]
                elif name in builtins:
                    module = None
                    continue
                else:
                    yield name, _MISSING, line
                    continue
                module = value if isinstance(value, types.ModuleType) else None
                yield name, value, line
            elif instruction.opname in ("LOAD_ATTR", "LOAD_METHOD") and module is not None:
                if hasattr(module, instruction.argval):
                    value = getattr(module, instruction.argval)
                    yield f"{module.__name__}.{instruction.argval}", value, line
                    module = value if isinstance(value, types.ModuleType) else None
            else:
                module = None


_MISSING = object()


def _line(instruction) -> int | None:
    """The source line an instruction starts, where it starts one (Python 3.10 to 3.13)."""
    number = getattr(instruction, "line_number", None)  # 3.13
    if number is not None:
        return number if instruction.starts_line else None
    start = instruction.starts_line
    return start if isinstance(start, int) and not isinstance(start, bool) else None


_TYPED = (int, float, complex, bool, str, bytes, type(None), np.ndarray, np.generic, type)


def _typed(value) -> bool:
    """Whether numba can read ``value`` as a global: a number, a string, an array, a class, a
    tuple of those (a namedtuple of offsets), a module, a function."""
    if isinstance(value, tuple):
        return all(_typed(v) for v in value)
    return isinstance(value, _TYPED) or callable(value) or isinstance(value, types.ModuleType)


def _check_code(cls, role: str, function, seen: set) -> None:
    """The function (role: course, begin, evaluate, observe, or a helper's name) compiled, and
    every global its code reads typed and compiled, down through the task's own helpers."""
    if id(function) in seen:
        return
    seen.add(id(function))
    if not _compiled(function):
        raise TaskError(
            f"{cls.__name__}.kernel's {role} function {function.__name__} ({_where(function)}) is"
            " not compiled: decorate it with @njit(inline='always') (quadenv.tasks.base.njit)"
        )
    python = _python(function)
    for name, value, line in _loads(function):
        where = f"{python.__code__.co_filename}:{line}"
        if value is _MISSING:
            raise TaskError(
                f"{cls.__name__}'s {role} function {python.__name__} reads the global {name!r},"
                f" which its module does not define ({where})"
            )
        if isinstance(value, types.FunctionType) and not _compiled(value) and _own(value):
            raise TaskError(
                f"{cls.__name__}'s {role} function {python.__name__} calls {name}"
                f" ({_where(value)}) at {where}, which is not compiled: decorate it with"
                " @njit(inline='always') (quadenv.tasks.base.njit), as a task's compiled functions"
                " may call compiled functions only"
            )
        if _compiled(value) and _own(_python(value)):
            _check_code(cls, name, value, seen)
        elif not _typed(value):
            raise TaskError(
                f"{cls.__name__}'s {role} function {python.__name__} reads the global {name}, a"
                f" {type(value).__name__}, at {where}: numba cannot type it in compiled code;"
                " make it a tuple, a number or an array (a namedtuple of offsets: Layout.at)"
            )


# ------------------------------------------------------------------------------------------------
# What the functions do, run as Python on one env's rows


class _Module:
    """A module seen by an interpreted copy of a function: its compiled functions interpreted."""

    def __init__(self, module: types.ModuleType, memo: dict) -> None:
        self._module, self._memo = module, memo

    def __getattr__(self, name: str):
        return _interpreted_value(getattr(self._module, name), self._memo)


def _interpreted_value(value, memo: dict):
    if _compiled(value) and isinstance(_python(value), types.FunctionType):
        return interpreted(value, memo)
    if isinstance(value, types.ModuleType) and value.__name__.startswith("quadenv"):
        return _Module(value, memo)
    if isinstance(value, types.ModuleType) and _own(value):
        return _Module(value, memo)
    return value


def interpreted(function, memo: dict | None = None):
    """A plain Python copy of a compiled function whose compiled callees are plain Python too."""
    memo = {} if memo is None else memo
    python = _python(function)
    if python in memo:
        return memo[python]
    names = dict(python.__globals__)
    copy = types.FunctionType(
        python.__code__, names, python.__name__, python.__defaults__, python.__closure__
    )
    memo[python] = copy
    codes, used = [python.__code__], set()
    while codes:
        code = codes.pop()
        used.update(code.co_names)
        codes += [c for c in code.co_consts if isinstance(c, types.CodeType)]
    for name in used & set(names):
        names[name] = _interpreted_value(names[name], memo)
    return copy


def _entries(task) -> str:
    return " + ".join(f"{e.name} {e.size}" for e in task.observation)


def _probe(task, fbuf, ibuf, goals, fconf, fixed_episode) -> None:
    cls = type(task)
    kernel = cls.kernel
    rows, ints = fbuf[:1].copy(), ibuf[:1].copy()
    course, config = goals[:1].copy(), fconf.copy()
    declared = sum(e.size for e in task.observation)
    if fixed_episode is not None:
        points, lo, hi = fixed_episode
        course[0, : len(points)] = points
        ints[0, IROW.count] = len(points)
        rows[0, ROW_LAYOUT.slice("lo")], rows[0, ROW_LAYOUT.slice("hi")] = lo, hi
    else:
        ints[0, IROW.count] = course.shape[1]
    state = task.start_center(None if fixed_episode is None else fixed_episode[0])
    rows[0, ROW.state : ROW.state + STATE_SIZE] = state
    s = tuple(float(v) for v in state)
    R = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    a = tuple(float(config[CONF.action_hover + j]) for j in range(4))
    obs = np.full((1, declared + _PROBE_PAD), np.nan, dtype=np.float32)
    memo: dict = {}
    with np.errstate(all="ignore"):
        _call(task, "begin", interpreted(kernel.begin, memo), 0, rows, ints, course, config)
        evaluate_args = (0, s, R, a, RUNNING, 1, rows, ints, course, config)
        result = _call(task, "evaluate", interpreted(kernel.evaluate, memo), *evaluate_args)
        observe_args = (obs, 0, s, R, 1, rows, ints, course, config)
        count = _call(task, "observe", interpreted(kernel.observe, memo), *observe_args)
    evaluate, observe = _python(kernel.evaluate), _python(kernel.observe)
    if result is not _FAILED:
        terms = result[1] if isinstance(result, tuple) and len(result) == 2 else None
        names = tuple(cls.reward_terms)
        if not isinstance(terms, tuple) or len(terms) != len(names):
            got = f"{len(terms)} terms" if isinstance(terms, tuple) else f"{result!r}"
            raise TaskError(
                f"{cls.__name__}'s evaluate function {evaluate.__name__} ({_where(evaluate)})"
                f" returns {got} where the task declares {len(names)} reward_terms {names}: it must"
                " return (code, terms), the terms a tuple in reward_terms order"
            )
        if not all(isinstance(t, (int, float, np.number)) and not isinstance(t, bool) for t in terms):
            raise TaskError(
                f"{cls.__name__}'s evaluate function {evaluate.__name__} ({_where(evaluate)})"
                f" returns terms that are not all numbers: {terms!r}"
            )
    if count is _FAILED:
        return
    written = ~np.isnan(obs[0])
    last = int(np.flatnonzero(written).max()) + 1 if written.any() else 0
    gaps = int((~written[:declared]).sum())
    if count != declared or last > declared or gaps:
        if last > declared:
            what = f"writes {last} entries"
        elif gaps:
            what = f"writes {declared - gaps} of its entries ({gaps} left unwritten)"
        else:
            what = f"writes {last} entries"
        raise TaskError(
            f"{cls.__name__}'s observe function {observe.__name__} ({_where(observe)}) {what} and"
            f" returns {count}, where the task declares {declared} ({_entries(task)}): it must"
            f" write obs[i, 0:{declared}] and return {declared} (a write past the declared entries"
            " writes into the next env's row in the compiled step)"
        )


_FAILED = object()


def _call(task, role: str, function, *args):
    """The interpreted function's result; an index past an array is the task's mistake (named),
    anything else the probe's (numba's numpy error model differs from Python's): left to the
    compiled step."""
    cls = type(task)
    try:
        return function(*args)
    except IndexError as error:
        python = _python(getattr(cls.kernel, role))
        declared = sum(e.size for e in task.observation)
        raise TaskError(
            f"{cls.__name__}'s {role} function {python.__name__} ({_where(python)}) indexes past"
            f" an array of one env's rows ({error}): the rows' sizes are its layouts'"
            f" (float_fields {cls.float_fields.size}, int_fields {cls.int_fields.size}, config"
            f" {cls.config_fields.size} and after, the observation {declared} + {_PROBE_PAD}"
            " checked)"
        ) from None
    except (ArithmeticError, TypeError, ValueError, AttributeError):
        return _FAILED


__all__ = ["TaskError", "check_task", "interpreted"]
