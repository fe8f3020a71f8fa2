"""Progress on the terminal, in one place: the console, the run's generation bar and its plain-line twin."""

from __future__ import annotations


def _console():
    from rich.console import Console

    return Console(highlight=False)


class _Pace:
    """Evaluations per second and the time left, from the records seen since the command started [s]."""

    def __init__(self, total: int):
        import time

        self.total, self.clock = total, time.perf_counter
        self.t0, self.first = self.clock(), None  # the first record seen: (generation, evaluations)

    def update(self, rec) -> tuple[float, float | None]:
        """(evaluations / s, seconds left or None) after ``rec``."""
        now = self.clock()
        if self.first is None:  # a resumed run starts counting at its first new generation
            self.first = (rec["generation"], rec["evaluations"])
        gens = rec["generation"] - self.first[0] + 1
        elapsed = max(now - self.t0, 1e-9)
        # a resumed run counts the evaluations after its first new generation (the total includes the old ones)
        evals = rec["evaluations"] if self.first[0] == 0 else rec["evaluations"] - self.first[1]
        rate = evals / elapsed
        left = self.total - rec["generation"] - 1
        return rate, (elapsed / gens * left if gens > 0 else None)


def _fmt_eta(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    m, s = divmod(int(round(seconds)), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def _with_progress(fn, total: int, quiet: bool):
    """Call ``fn(progress_callback, batch_progress_callback)``: a rich bar (generation, evaluations per
    second, best so far, ETA) on a terminal, plain lines with the same numbers otherwise. The batch callback
    reports the chunks of a generation too large to evaluate at once."""
    console = _console()
    pace = _Pace(total)

    def chunk_line(generation, done, n):
        return f"gen {generation + 1:>4}/{total}  episodes {done}/{n}"

    def line(rec, rate, eta):
        return (f"gen {rec['generation'] + 1:>4}/{total}  best {rec['best_score']:8.4f}  "
                f"mean {rec['mean_score']:8.4f}  best so far {rec['best_so_far']:8.4f}  "
                f"evals {rec['evaluations']:>6}  flipped {rec['flipped']}  unstable {rec.get('unstable', 0)}  "
                f"{rec['wall_s']:.2f} s  {rate:.1f} evals/s  ETA {_fmt_eta(eta)}")

    if quiet:
        return fn(None, None)
    if not console.is_terminal:
        def plain(rec):
            print(line(rec, *pace.update(rec)), flush=True)

        return fn(plain, lambda g, d, n: print(chunk_line(g, d, n), flush=True))
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("generation"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("ETA {task.fields[eta]}"), TextColumn("{task.fields[rate]}"),
                  TextColumn("{task.fields[best]}"), console=console) as bar:
        task = bar.add_task("run", total=total, best="", rate="", eta="-")

        def progress(rec):
            rate, eta = pace.update(rec)
            bar.console.print(line(rec, rate, eta))
            bar.update(task, completed=rec["generation"] + 1, best=f"best so far {rec['best_so_far']:.4f}",
                       rate=f"{rate:.1f} evals/s", eta=_fmt_eta(eta))

        def batches(generation, done, n):
            bar.update(task, best=chunk_line(generation, done, n))

        return fn(progress, batches)
