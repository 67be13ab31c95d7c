"""The stages agree on task names: every task the semantics table can emit, the executor runs."""

from cye.execution import DEFAULT_TASKS, PROGRAM_COMMANDS, known_tasks
from cye.intention import load_semantics


def test_every_semantics_task_is_known_to_the_executor():
    semantics = load_semantics()
    emitted = {entry.task for entry in semantics.entries}
    assert emitted <= known_tasks(DEFAULT_TASKS) | set(PROGRAM_COMMANDS)
