"""From a task request to primitives: the one mapping Table 2's task names plug into (§3.2, §3.3).

Intention interpretation (the semantics table, Table 2) names a *task* and its parameters; the
execution module runs it as a sequence of the primitives of Table 3. `task_primitives` is the only
place where a task name becomes primitives. Two kinds of task names exist:

* **primitive tasks** (`DEFAULT_TASKS`): a name and a factory ``params -> primitives``:

  ==================  ==================================  ===================================
  task                params                              primitives
  ==================  ==================================  ===================================
  ``stop``            —                                   ``Stop()``
  ``goto``            ``x``, ``y``                        ``Goto(x, y)``
  ``gohome``          —                                   ``GoHome()``
  ``area_coverage``   ``x0``, ``y0``, ``x1``, ``y1``      ``AreaCoverage(x0, y0, x1, y1)``
  ``vacuum``          ``on`` (bool, or 0/1)               ``Vacuum(on)``
  ``move``            ``v``; ``direction``, ``duration``  ``Move(v, direction, duration)``
  ``turn``            ``omega``; ``duration``             ``Turn(omega, duration)``
  ==================  ==================================  ===================================

  Optional parameters take the primitive's defaults; parameters a factory does not use are
  ignored (fusion may carry more, e.g. the words heard). A semantics table may add tasks by
  passing its own mapping, e.g. ``{**DEFAULT_TASKS, "vacuum_area": my_factory}``, to `Executor`.

* **program commands** (`PROGRAM_COMMANDS`): ``program`` {``name``}, ``complete`` {optional
  ``name``} and ``execute_program`` {``name``}; they act on programming by doing (§3.3) and are
  handled by the executor itself.

A task name the mapping does not know, or missing parameters, are programmer errors (the
semantics table and this mapping disagree): they raise ValueError; `known_tasks` lets a
semantics table check its names when it is loaded. Wrong parameter types raise TypeError.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import Any

from cye.types import (
    AreaCoverage,
    GoHome,
    Goto,
    Move,
    Primitive,
    Stop,
    Turn,
    Vacuum,
)

__all__ = [
    "DEFAULT_TASKS",
    "PROGRAM_COMMANDS",
    "PrimitiveFactory",
    "known_tasks",
    "task_primitives",
]

#: A task's factory: the request's params -> the primitives the task runs, in order.
PrimitiveFactory = Callable[[Mapping[str, Any]], Sequence[Primitive]]

#: Task names that act on programs (Table 2's low-priority rows), handled by the executor.
PROGRAM_COMMANDS: tuple[str, ...] = ("program_record", "program_complete", "program_execute")


def _need(task: str, params: Mapping[str, Any], *names: str) -> list[Any]:
    missing = [n for n in names if n not in params]
    if missing:
        raise ValueError(f"task {task!r} needs param(s) {missing}, got {sorted(params)}")
    return [params[n] for n in names]


def _optional(params: Mapping[str, Any], *names: str) -> dict[str, Any]:
    return {n: params[n] for n in names if n in params}


def _vacuum(params: Mapping[str, Any]) -> tuple[Primitive, ...]:
    (on,) = _need("vacuum", params, "on")
    if not isinstance(on, bool):
        if isinstance(on, int) and on in (0, 1):
            on = bool(on)
        else:
            raise TypeError(f"task 'vacuum' param 'on' must be a bool (or 0/1), got {on!r}")
    return (Vacuum(on=on),)


DEFAULT_TASKS: Mapping[str, PrimitiveFactory] = MappingProxyType(
    {
        "stop": lambda p: (Stop(),),
        "goto": lambda p: (Goto(*_need("goto", p, "x", "y")),),
        "gohome": lambda p: (GoHome(),),
        "area_coverage": lambda p: (
            AreaCoverage(*_need("area_coverage", p, "x0", "y0", "x1", "y1")),
        ),
        "vacuum": _vacuum,
        "move": lambda p: (Move(*_need("move", p, "v"), **_optional(p, "direction", "duration")),),
        "turn": lambda p: (Turn(*_need("turn", p, "omega"), **_optional(p, "duration")),),
    }
)


def known_tasks(tasks: Mapping[str, PrimitiveFactory] = DEFAULT_TASKS) -> frozenset[str]:
    """Every task name the executor accepts with this mapping (primitive tasks + commands)."""
    return frozenset(tasks) | frozenset(PROGRAM_COMMANDS)


def task_primitives(
    task: str,
    params: Mapping[str, Any],
    tasks: Mapping[str, PrimitiveFactory] = DEFAULT_TASKS,
) -> tuple[Primitive, ...]:
    """The primitives (Table 3) that primitive task `task` runs with `params` (Table 2).

    Raises ValueError for a program command (see `PROGRAM_COMMANDS`), an unknown task name, a
    missing parameter, an empty result or a Stop inside a longer sequence (Stop is a task on its
    own); TypeError for parameters of the wrong type.
    """
    if not isinstance(task, str):
        raise TypeError(f"task must be a str, got {task!r}")
    if not isinstance(params, Mapping):
        raise TypeError(f"params must be a Mapping, got {params!r}")
    if task in PROGRAM_COMMANDS:
        raise ValueError(f"{task!r} is a program command, not a primitive task")
    factory = tasks.get(task)
    if factory is None:
        raise ValueError(f"unknown task {task!r}; known: {sorted(known_tasks(tasks))}")
    prims = tuple(factory(params))
    if not prims:
        raise ValueError(f"task {task!r} maps to no primitive")
    for p in prims:
        if not isinstance(p, Primitive):
            raise TypeError(f"task {task!r} produced {p!r}, not a primitive")
        if p.kind == "continue":
            raise ValueError(f"task {task!r}: Continue is not a task's primitive")
    if len(prims) > 1 and any(p.kind == "stop" for p in prims):
        raise ValueError(f"task {task!r}: Stop must be a task on its own")
    return prims
