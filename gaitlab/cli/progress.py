"""Progress on the terminal, in one place: the console, a run's generation bar and a study's bar over its runs,
each with a plain-line twin when the output is not a terminal.

Elapsed time, time left and rates come from rich's progress tasks and columns (``TimeRemainingColumn``,
rich's speed estimate over the whole command), on a terminal and in the plain lines alike.
"""

from __future__ import annotations

from contextlib import contextmanager

#: Seconds over which rich estimates speed and time left: the whole command (generations may take minutes).
_SPEED_PERIOD = 7 * 24 * 3600.0


def _console(stderr: bool = False):
    from rich.console import Console

    return Console(highlight=False, stderr=stderr)


def _columns(what: str) -> list:
    """The columns of a bar over ``what`` (``generation``, ``run``): done of total, elapsed, time left, and the
    task's ``status`` field."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return [TextColumn(what), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("ETA"),
            TimeRemainingColumn(compact=True), TextColumn("{task.fields[status]}")]


def _eta(task) -> str:
    """Time left of a rich task as its TimeRemainingColumn shows it (``--:--`` before an estimate)."""
    from rich.progress import TimeRemainingColumn

    return TimeRemainingColumn(compact=True).render(task).plain


def _task(bar, task_id):
    """The rich Task ``task_id`` of Progress ``bar``."""
    return next(t for t in bar.tasks if t.id == task_id)


def _rate(task) -> str:
    """Rich's speed estimate of a task in its units per second (``-`` before an estimate)."""
    speed = task.speed
    return "-" if speed is None else f"{speed:.1f}"


def _bars(console, what: str, quiet_terminal: bool):
    """A rich Progress with :func:`_columns`; not drawn (its tasks still keep time) off a terminal or when
    ``quiet_terminal``."""
    from rich.progress import Progress

    return Progress(*_columns(what), console=console, disable=quiet_terminal or not console.is_terminal,
                    speed_estimate_period=_SPEED_PERIOD)


def jitter_note(rec) -> str:
    """Why a generation's best is above the best so far: its episodes had another length (a GA's jittered
    t_max), and only episodes of the run's length count for the best so far ('' otherwise)."""
    if rec["best_score"] <= rec["best_so_far"]:
        return ""
    return f"  ({rec['duration_s']:.2f} s episodes, jittered t_max: not counted for best so far)"


def _with_progress(fn, total: int, quiet: bool):
    """Call ``fn(progress_callback, batch_progress_callback)``: a rich bar (generation, evaluations per
    second, best so far, time left) on a terminal, plain lines with the same numbers otherwise. The batch
    callback reports the chunks of a generation too large to evaluate at once."""
    if quiet:
        return fn(None, None)
    console = _console()

    def chunk_line(generation, done, n):
        return f"gen {generation + 1:>4}/{total}  episodes {done}/{n}"

    def line(rec, gens, evals):
        return (f"gen {rec['generation'] + 1:>4}/{total}  best {rec['best_score']:8.4f}  "
                f"mean {rec['mean_score']:8.4f}  best so far {rec['best_so_far']:8.4f}  "
                f"evals {rec['evaluations']:>6}  flipped {rec['flipped']}  unstable {rec.get('unstable', 0)}  "
                f"{rec['wall_s']:.2f} s  {_rate(evals)} evals/s  ETA {_eta(gens)}{jitter_note(rec)}")

    with _bars(console, "generation", False) as bar:
        gens = bar.add_task("run", total=total, status="")
        evals = bar.add_task("evaluations", total=None, visible=False, status="")  # rich's rate of evaluations

        def progress(rec):
            # rich's estimates start at the first record (a resumed run's too: its old generations do not
            # count) and move with every later one
            bar.update(evals, completed=rec["evaluations"])
            bar.update(gens, completed=rec["generation"] + 1,
                       status=f"{_rate(_task(bar, evals))} evals/s  best so far {rec['best_so_far']:.4f}")
            text = line(rec, _task(bar, gens), _task(bar, evals))
            if bar.disable:
                print(text, flush=True)
            else:
                bar.console.print(text)

        def batches(generation, done, n):
            if bar.disable:
                print(chunk_line(generation, done, n), flush=True)
            else:
                bar.update(gens, status=chunk_line(generation, done, n))

        return fn(progress, batches)


@contextmanager
def study_progress(total: int, what: str = "run", err: bool = False):
    """A bar over a study's ``total`` runs (done, elapsed, time left) on a terminal; yields ``note(text)``,
    which prints a finished run's line above the bar and advances it. Off a terminal the lines are printed
    with the time left appended. ``err``: on stderr (a ``--json`` command keeps stdout for its JSON)."""
    console = _console(stderr=err)
    with _bars(console, what, False) as bar:
        task = bar.add_task(what, total=total, status="")

        def note(text: str) -> None:
            bar.advance(task)
            if bar.disable:
                console.print(f"{text}  (ETA {_eta(_task(bar, task))})", soft_wrap=True)
            else:
                bar.console.print(text, soft_wrap=True)

        yield note
