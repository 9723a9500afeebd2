"""The README's shell commands run as written: the fenced blocks marked ``<!-- runnable -->`` are run from the
repository's root, and every ``make`` target the others name exists with a recipe make can expand."""

from __future__ import annotations

import re
import shlex
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUNNABLE_MARK = "<!-- runnable -->"


def fenced_shell_blocks(text: str) -> list[tuple[bool, list[str]]]:
    """(marked runnable, command lines without their comments) of every ```bash block."""
    blocks, lines = [], text.splitlines()
    for index, line in enumerate(lines):
        if line.strip() != "```bash":
            continue
        marked = index > 0 and lines[index - 1].strip() == RUNNABLE_MARK
        end = next(j for j in range(index + 1, len(lines)) if lines[j].strip() == "```")
        commands = [re.sub(r"\s+#.*$", "", raw).strip() for raw in lines[index + 1:end]]
        blocks.append((marked, [c for c in commands if c and not c.startswith("#")]))
    return blocks


BLOCKS = fenced_shell_blocks((ROOT / "README.md").read_text())
RUNNABLE = [command for marked, commands in BLOCKS if marked for command in commands]
MAKE_TARGETS = [command.split()[1] for marked, commands in BLOCKS if not marked for command in commands
                if command.startswith("make ")]


def test_the_readme_has_commands_marked_runnable_and_make_targets():
    assert len(RUNNABLE) >= 3 and {"demo", "test"} <= set(MAKE_TARGETS)


@pytest.mark.parametrize("command", RUNNABLE)
def test_a_runnable_readme_command_runs_as_written(command):
    program = shlex.split(command)[0]
    if not (ROOT / program).exists() and "/" in program:
        pytest.skip(f"{program} is made by make setup")
    done = subprocess.run(command, shell=True, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"{command!r} exited {done.returncode}: {done.stderr[-2000:]}"
    assert done.stdout.strip(), f"{command!r} printed nothing"


@pytest.mark.parametrize("target", MAKE_TARGETS)
def test_a_make_target_the_readme_names_exists(target):
    done = subprocess.run(["make", "-n", target], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, f"make -n {target}: {done.stderr}"
    assert done.stdout.strip()
