"""Many bakes at once: one child process per file, a few at a time, with a result per file.

The runner knows nothing about Blender: it is given the command line that starts a child
running ``footfall bake`` (a Blender binary, or the bpy wheel with the extension's own
``operators/wheel_cli.py``) and the files to bake. What it guarantees:

- one file that fails (bad input, a crash, a timeout) fails alone, with its reason;
- an output appears under its final name only once complete: the child writes a partial
  file next to it, renamed when the child succeeded; partial files and the batch's working
  folder are named for this process (``temporaries``), so that after a kill the next bake or
  batch knows them for abandoned; the folders a child uses also name the child, so they stay
  while a child of a killed batch bakes on;
- Ctrl-C (KeyboardInterrupt; the command line turns SIGTERM into one too) stops the
  children, removes every partial file and returns what was done, with ``interrupted`` set.

Progress is one flushed line per event, ``footfall: [3/6] ...``, which a terminal and a farm
log both show well.
"""

from __future__ import annotations

import json
import os
import pathlib
import queue
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

from . import temporaries

# A child's progress lines are passed on; its last error line is the file's reason; its last
# other "footfall: " line is the file's summary.
PROGRESS_PREFIX = "footfall: progress: "
ERROR_PREFIX = "footfall: error: "
SUMMARY_PREFIX = "footfall: "
# How long stopped children get to clean up after SIGINT before they are killed.
STOP_GRACE_S = 5.0
# Lines of a failed child's output kept in its result, for crashes with no error line.
OUTPUT_TAIL_LINES = 20


@dataclass(frozen=True)
class FileJob:
    """One file to bake. ``argv`` is the ``bake`` command line without ``--output`` and
    ``--report``, which the runner adds."""

    input: pathlib.Path
    output: pathlib.Path
    argv: tuple[str, ...]


@dataclass
class FileResult:
    """What happened to one file; ``status`` is ok, failed, interrupted or not_run."""

    input: pathlib.Path
    output: pathlib.Path
    status: str = "not_run"
    reason: str | None = None
    exit_code: int | None = None
    wall_s: float | None = None
    summary: str | None = None
    report: dict | None = None
    output_tail: list[str] = field(default_factory=list)

    def as_json(self) -> dict:
        entry = {
            "input": str(self.input),
            "output": str(self.output) if self.status == "ok" else None,
            "status": self.status,
            "reason": self.reason,
            "exit_code": self.exit_code,
            "wall_s": None if self.wall_s is None else round(self.wall_s, 3),
            "summary": self.summary,
            "report": self.report,
        }
        if self.status == "failed" and self.output_tail:
            entry["output_tail"] = self.output_tail
        return entry


@dataclass(frozen=True)
class BatchOutcome:
    results: list[FileResult]
    interrupted: bool
    wall_s: float


class _Running:
    """A child baking one file, and its output reader."""

    def __init__(self, index, job, result, command, workdir, events, env):
        self.index, self.job, self.result = index, job, result
        mark = temporaries.new_mark()
        # Next to the output, so the final rename stays on one file system. Every temporary
        # the child writes for it (its own temporary, Blender's "@" file) contains the mark.
        self.partial = temporaries.temporary_file(job.output, mark)
        self.pattern = f"*{mark}*"
        self.report_path = workdir / f"{mark}.json"
        self.started = time.perf_counter()
        argv = [*command, *job.argv, "--output", str(self.partial),
                "--report", str(self.report_path)]
        job.output.parent.mkdir(parents=True, exist_ok=True)
        self.process = subprocess.Popen(
            argv,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            errors="replace",
            bufsize=1,
            env=env,
        )
        # The child's own files are in the batch's folder, and its program may be in another
        # temporary folder of this process: they stay while the child runs, even if this batch
        # is killed.
        for folder in (workdir, *temporaries.holding_folders(command)):
            temporaries.add_writer(folder, self.process.pid)
        self.lines: list[str] = []
        self.reader = threading.Thread(target=self._read, args=(events,), daemon=True)
        self.reader.start()

    def _read(self, events):
        with self.process.stdout:
            for line in self.process.stdout:
                events.put((self.index, line.rstrip("\n")))
        events.put((self.index, None))

    def remove_partials(self) -> None:
        for path in self.job.output.parent.glob(self.pattern):
            path.unlink(missing_ok=True)


def _reason(lines: list[str], code: int) -> str:
    errors = [line[len(ERROR_PREFIX):] for line in lines if line.startswith(ERROR_PREFIX)]
    if errors:
        return errors[-1]
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = str(-code)
        return f"the bake process stopped on signal {name} (see output_tail)"
    last = next((line for line in reversed(lines) if line.strip()), "no output")
    return f"exit code {code}: {last}"


class _Batch:
    """The state of one :func:`run`: the files still to start, the children baking and every
    file's result, in the jobs' order."""

    def __init__(self, jobs, command, child_env, log, verbose, timeout_s):
        self.command, self.child_env, self.log = command, child_env, log
        self.verbose, self.timeout_s = verbose, timeout_s
        self.results = [FileResult(job.input, job.output) for job in jobs]
        self.count = len(jobs)
        self.width = len(str(self.count))
        self.pending = list(enumerate(jobs))
        self.running: dict[int, _Running] = {}
        self.events: queue.SimpleQueue = queue.SimpleQueue()
        self.workdir = temporaries.temporary_folder(pathlib.Path(tempfile.gettempdir()), "batch")

    def tag(self, index):
        return f"footfall: [{index + 1:>{self.width}}/{self.count}]"

    def start(self, index, job):
        private = self.workdir / f"child-{index}"
        private.mkdir()
        env = self.child_env(private) if self.child_env else None
        self.log(f"{self.tag(index)} start {job.input}")
        try:
            self.running[index] = _Running(
                index, job, self.results[index], self.command, self.workdir, self.events, env
            )
        except OSError as error:
            result = self.results[index]
            result.status, result.reason = "failed", f"cannot start {self.command[0]}: {error}"
            self.log(f"{self.tag(index)} FAILED {job.input}: {result.reason}")

    def receive(self, index, line):
        """A line child ``index`` printed, or None where its output ended."""
        child = self.running.get(index)  # None: nothing came, or a child already finished
        if child is None:
            return
        if line is None:
            self.finish(child)
            return
        child.lines.append(line)
        if line.startswith(PROGRESS_PREFIX):
            self.log(f"{self.tag(index)} {child.job.input.name}: {line[len(PROGRESS_PREFIX):]}")
        elif self.verbose:
            self.log(f"{self.tag(index)} {child.job.input.name}: {line}")

    def kill_overdue(self):
        now = time.perf_counter()
        for child in [c for c in self.running.values() if now - c.started > self.timeout_s]:
            child.process.kill()
            self.finish(child, timed_out=True)

    def finish(self, child: _Running, timed_out: bool = False):
        code = child.process.wait()
        child.reader.join()
        result = child.result
        result.exit_code, result.wall_s = code, time.perf_counter() - child.started
        if code == 0 and not timed_out and child.partial.is_file():
            os.replace(child.partial, child.job.output)
            result.status = "ok"
            try:
                result.report = json.loads(child.report_path.read_text())
            except (OSError, ValueError):
                result.report = None
            summaries = [
                line[len(SUMMARY_PREFIX):] for line in child.lines
                if line.startswith(SUMMARY_PREFIX) and not line.startswith(PROGRESS_PREFIX)
            ]
            # The child names the partial file it wrote: name the output instead.
            summary = summaries[-1].rsplit(" -> ", 1)[0] if summaries else "baked"
            result.summary = f"{summary} -> {child.job.output}"
            took = f"in {result.wall_s:.1f} s"
            self.log(f"{self.tag(child.index)} ok {child.job.input} {took}: {result.summary}")
        else:
            child.remove_partials()
            result.status = "failed"
            if timed_out:
                result.reason = f"timed out after {self.timeout_s:g} s"
            elif code == 0:
                result.reason = "the bake wrote no output file"
            else:
                result.reason = _reason(child.lines, code)
            result.output_tail = child.lines[-OUTPUT_TAIL_LINES:]
            took = f"in {result.wall_s:.1f} s"
            self.log(f"{self.tag(child.index)} FAILED {child.job.input} {took}: {result.reason}")
        child.report_path.unlink(missing_ok=True)
        del self.running[child.index]

    def interrupt(self):
        """Stop the children still baking; their files are interrupted, not failed."""
        _stop(list(self.running.values()))
        for child in self.running.values():
            child.result.status = "interrupted"
            child.result.reason = "the batch was interrupted"
            child.result.wall_s = time.perf_counter() - child.started
        self.running.clear()


def run(
    jobs: list[FileJob],
    command: list[str],
    parallel: int = 1,
    timeout_s: float | None = None,
    child_env: Callable[[pathlib.Path], dict] | None = None,
    log: Callable[[str], None] = lambda line: print(line, flush=True),
    verbose: bool = False,
) -> BatchOutcome:
    """Bake every job in a child process, ``parallel`` at a time.

    Parameters
    ----------
    jobs : the files, in order
    command : argv that starts ``footfall`` in a child; the ``bake`` arguments follow it
    parallel : how many children run at once (>= 1)
    timeout_s : a child running longer is killed and its file fails
    child_env : given a private folder for the child, returns its environment (None: ours)
    log : where the progress lines go
    verbose : pass on every line a child prints, not only its progress
    """
    started = time.perf_counter()
    work = _Batch(jobs, command, child_env, log, verbose, timeout_s)
    interrupted = False
    try:
        while work.pending or work.running:
            while work.pending and len(work.running) < parallel:
                work.start(*work.pending.pop(0))
            if not work.running:
                continue
            try:
                index, line = work.events.get(timeout=0.2)
            except queue.Empty:
                index, line = None, None
            work.receive(index, line)
            if timeout_s is not None:
                work.kill_overdue()
    except KeyboardInterrupt:
        interrupted = True
        work.interrupt()
    finally:
        for child in list(work.running.values()):  # only after an unexpected error
            _stop([child])
        shutil.rmtree(work.workdir, ignore_errors=True)
    return BatchOutcome(work.results, interrupted, time.perf_counter() - started)


def _stop(children: list[_Running]) -> None:
    """Ask the children to stop (SIGINT: they clean up after themselves), kill those that do
    not in time, and remove whatever partial files are left. A second Ctrl-C meanwhile is
    ignored, so that the clean-up finishes."""
    ignoring = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if ignoring else None
    try:
        _stop_children(children)
    finally:
        if ignoring:
            signal.signal(signal.SIGINT, previous)


def _stop_children(children: list[_Running]) -> None:
    for child in children:
        if child.process.poll() is None:
            child.process.send_signal(signal.SIGINT)
    deadline = time.perf_counter() + STOP_GRACE_S
    for child in children:
        try:
            child.process.wait(timeout=max(0.0, deadline - time.perf_counter()))
        except subprocess.TimeoutExpired:
            child.process.kill()
            child.process.wait()
        child.reader.join(timeout=1.0)
        child.remove_partials()
