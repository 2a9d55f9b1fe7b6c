"""The Makefile's set-up: it finds the interpreters the bpy wheels need (Python 3.11 up to
Blender 5.0, 3.13 from 5.1) on PATH or in pyenv's versions folder, and refuses one it cannot use
with one line, within seconds, before it creates anything.

Each case runs ``make`` as a user would, with fake interpreters: this test's own Python, made to
report another version. A fake that got as far as ``-m venv`` would create an environment, and
the tests would see it.
"""

import os
import pathlib
import re
import shutil
import subprocess
import sys
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
MAKE = shutil.which("make")
pytestmark = pytest.mark.skipif(
    MAKE is None and os.environ.get("CI") != "true", reason="needs make (CI has it: it runs make test)"
)


def fake_python(path: pathlib.Path, version: str) -> pathlib.Path:
    """An interpreter at ``path`` that says it is Python ``version`` (X.Y) at ``path`` to
    whatever asks (``-c``), and is otherwise this test's own Python."""
    major, minor = version.split(".")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        "#!/bin/sh\n"
        'if [ "$1" = -c ]; then\n'
        '    code=$2; shift 2\n'
        f'    exec "{sys.executable}" -c "import sys; sys.version_info = ({major}, {minor}, 1, \'final\', 0); '
        f'sys.executable = \'{path}\'\n$code" "$@"\n'
        "fi\n"
        f'exec "{sys.executable}" "$@"\n'
    )
    path.chmod(0o755)
    return path


def environment(**changes) -> dict:
    """This process's environment without what would steer make from outside: an enclosing
    ``make test``'s flags and variables, CI, and the interpreters named."""
    env = {
        key: value for key, value in os.environ.items()
        if key not in {"MAKEFLAGS", "MFLAGS", "MAKELEVEL", "MAKEOVERRIDES", "CI", "PYTHON", "PYTHON311", "PYTHON313"}
    }
    env.update(changes)
    return env


def run_make(tmp_path, *arguments, env=None) -> tuple[subprocess.CompletedProcess, float]:
    """``make ARGUMENTS`` in the source tree, with its environments and outputs under
    ``tmp_path``; returns the result and its seconds."""
    start = time.perf_counter()
    done = subprocess.run(
        [MAKE, *arguments, f"VENV={tmp_path / 'venv'}", f"OUT={tmp_path / 'out'}"],
        cwd=ROOT, env=env or environment(), capture_output=True, text=True, timeout=60,
    )
    return done, time.perf_counter() - start


def only_path(tmp_path, python_versions: dict) -> dict:
    """An environment whose PATH holds the few tools make's shell needs and fake interpreters
    ``{name: X.Y}``, and whose pyenv folder is empty: nothing else is found."""
    folder = tmp_path / "bin"
    folder.mkdir()
    for tool in ("sh", "sort", "cut"):
        (folder / tool).symlink_to(shutil.which(tool))
    for name, version in python_versions.items():
        fake_python(folder / name, version)
    return environment(PATH=str(folder), PYENV_ROOT=str(tmp_path / "pyenv"), HOME=str(tmp_path))


def created(tmp_path) -> list[str]:
    """What make left in ``tmp_path``, besides the fakes the test made there."""
    return sorted(p.name for p in tmp_path.iterdir() if p.name not in {"bin", "fake", "pyenv"})


@pytest.fixture
def source_tree_unchanged():
    """The source tree's top level is the same after the test as before."""
    before = sorted(p.name for p in ROOT.iterdir())
    yield
    assert sorted(p.name for p in ROOT.iterdir()) == before


def _python_3_12_interpreters():
    found = subprocess.run(["sh", "tools/python.sh", "find", "3.12"], cwd=ROOT, capture_output=True, text=True)
    return ["fake"] + (["installed"] if found.stdout.strip() else [])


@pytest.mark.parametrize("kind", _python_3_12_interpreters())
def test_demo_with_python_3_12_stops_in_seconds_with_one_line_creating_nothing(
    tmp_path, kind, source_tree_unchanged
):
    if kind == "fake":
        python = fake_python(tmp_path / "fake" / "python3.12", "3.12")
    else:  # the real one, where this machine has it (pyenv's, here)
        python = subprocess.run(
            ["sh", "tools/python.sh", "find", "3.12"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
    done, seconds = run_make(tmp_path, "demo", f"PYTHON={python}")
    assert done.returncode != 0
    assert seconds < 10
    assert done.stdout == ""
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert f"{python} is Python 3.12" in lines[0]
    assert "Python 3.11" in lines[0] and "3.13" in lines[0]
    assert "make demo PYTHON=python3.11" in lines[0]
    assert created(tmp_path) == []


def test_an_interpreter_that_does_not_run_is_named_in_one_line(tmp_path, source_tree_unchanged):
    missing = tmp_path / "fake" / "python3.11"
    done, seconds = run_make(tmp_path, "demo", f"PYTHON={missing}")
    assert done.returncode != 0 and seconds < 10
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f"PYTHON={missing} does not run" in lines[0], done.stderr
    assert created(tmp_path) == []


def test_an_override_of_the_wrong_version_is_refused(tmp_path, source_tree_unchanged):
    python = fake_python(tmp_path / "fake" / "python3", "3.11")
    done, _ = run_make(tmp_path, "-n", "test", f"PYTHON313={python}")
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{python} is Python 3.11" in lines[0] and "need Python 3.13" in lines[0]
    assert created(tmp_path) == []


@pytest.mark.parametrize("present, missing", [("3.11", "3.13"), ("3.13", "3.11")])
def test_a_missing_python_skips_its_lines_saying_so_but_fails_under_ci(tmp_path, present, missing):
    env = only_path(tmp_path, {f"python{present}": present})
    done, _ = run_make(tmp_path, "-n", "test", env=env)
    assert done.returncode == 0, done.stderr
    said = [line for line in done.stdout.splitlines() if line.startswith("footfall: no Python")]
    assert len(said) == 1 and f"no Python {missing} " in said[0] and f"PYTHON{missing.replace('.', '')}=" in said[0]
    skipped = set(re.search(r"skipping Blender ([\d. ]+) \(", said[0]).group(1).split())
    # The dry run sets up and tests the other lines only.
    planned = set(re.findall(r"bpy-(\d+\.\d+\.\d+)/", done.stdout)) | set(
        re.search(r"for v in ([\d. ]+); do", done.stdout).group(1).split()
    )
    assert skipped and planned and not skipped & planned

    done, _ = run_make(tmp_path, "-n", "test", env={**env, "CI": "true"})
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f"No Python {missing} found" in lines[0] and "CI tests every line" in lines[0]
    assert "for v in" not in done.stdout
    assert created(tmp_path) == []


def test_pythons_are_found_in_pyenvs_versions_when_its_shims_do_not_run(tmp_path):
    """pyenv's shim for a version that is not pyenv's global one answers "command not found";
    the interpreter itself is in ``$(pyenv root)/versions/X.Y.Z/bin``: the newest patch wins."""
    env = only_path(tmp_path, {})
    shim = tmp_path / "bin" / "python3.13"
    shim.write_text("#!/bin/sh\necho \"pyenv: python3.13: command not found\" >&2\nexit 127\n")
    shim.chmod(0o755)
    for patch in ("3.13.2", "3.13.10", "3.11.7"):
        fake_python(tmp_path / "pyenv" / "versions" / patch / "bin" / f"python{patch[:4]}", patch[:4])
    newest = tmp_path / "pyenv" / "versions" / "3.13.10" / "bin" / "python3.13"
    done, _ = run_make(tmp_path, "-n", "demo", env=env)
    assert done.returncode == 0, done.stderr
    said = [line for line in done.stdout.splitlines() if line.startswith("footfall: Blender")]
    assert len(said) == 1 and "Python 3.13" in said[0] and said[0].endswith(str(newest)), done.stdout
    assert f"{newest} -m venv" in done.stdout
