"""The run's side processes: the PNG plots and the report page, each made by a forked process
on the other core while this one computes the trial (:class:`PlotProcess`, :class:`PageProcess`)."""

from __future__ import annotations

import contextlib
import logging
import threading
from pathlib import Path
from typing import Any

from pipeline.errors import UnloaderError

log = logging.getLogger(__name__)


class SideProcess:
    """A process forked now that gets ready (imports, warm-up) while this one computes the trial,
    then makes its part of the run's outputs from what it is sent.

    :meth:`send` passes it a part (pickled; a thread of the child takes it off the pipe at once,
    so this process never waits on a busy child), ``send(..., last=True)`` the last one; :meth:`result`
    waits for its answer, a failure in the child as ``("error", message)``. :meth:`stop` ends
    it if the run stops first (idempotent). Without ``fork`` (not Linux/macOS), or with a part
    that cannot be pickled, ``process`` is None and the caller does the work itself.
    Subclasses define :meth:`prepare` (in the child, before the first part), :meth:`session`
    (a context around the parts), :meth:`handle` (one part) and :meth:`answer` (after the last).
    """

    def __init__(self) -> None:
        import multiprocessing

        self.process = None
        self._sent: dict[str, Any] = {}
        if "fork" not in multiprocessing.get_all_start_methods():
            return
        context = multiprocessing.get_context("fork")
        self._parts_in, self._parts_out = context.Pipe(duplex=False)
        self._result_in, self._result_out = context.Pipe(duplex=False)
        self.process = context.Process(target=self._child, daemon=True)
        self.process.start()
        self._parts_in.close()
        self._result_out.close()

    def prepare(self) -> None:
        """In the child, while the trial is computed: the one-time costs of its work."""

    def session(self):
        return contextlib.nullcontext()

    def handle(self, part) -> None:
        raise NotImplementedError

    def ahead(self) -> list:
        """Work the child does (in :meth:`session`, in order) while no part is waiting."""
        return []

    def answer(self):
        return None

    def _child(self) -> None:
        import gc
        import pickle
        import queue

        # The objects inherited from this process left out of the child's collections: a collection
        # would walk (and write to) every one of them, copying the parent's memory page by page.
        gc.freeze()
        self._parts_out.close()
        self._result_in.close()
        inbox: queue.SimpleQueue = queue.SimpleQueue()

        def receive() -> None:  # empties the pipe while the child works: the parent never blocks on it
            try:
                while True:
                    inbox.put(self._parts_in.recv_bytes())
            except (EOFError, OSError):
                inbox.put(None)

        threading.Thread(target=receive, daemon=True).start()
        try:
            self.prepare()
            with self.session():
                ahead = list(self.ahead())
                while True:
                    try:
                        message = inbox.get(block=not ahead)
                    except queue.Empty:  # nothing to do yet: the next piece of work ahead
                        ahead.pop(0)()
                        continue
                    if message is None:  # the run ended before its last part: nothing to answer
                        return
                    last, part = pickle.loads(message)
                    self.handle(part)
                    if last:
                        break
                result = ("ok", self.answer())
        except BaseException as exc:  # reported by the parent
            result = ("error", f"{type(exc).__name__}: {exc}")
        try:
            self._result_out.send(result)
        except OSError:  # the parent stopped waiting
            pass

    def send(self, part, *, last: bool = False) -> bool:
        """Pass ``part`` to the child; False (and the child stopped) when there is none or it does not pickle."""
        import pickle

        if self.process is None:
            return False
        try:
            payload = pickle.dumps((last, part), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as error:  # noqa: BLE001 - any object pickle refuses; the caller does the work
            log.debug("%s: part not picklable (%s): done in this process", type(self).__name__, error)
            self.stop()
            return False
        try:
            self._parts_out.send_bytes(payload)
        except OSError:  # the child failed before: result() reads its message
            pass
        if last:
            self._parts_out.close()
        return True

    def result(self) -> tuple[str, Any]:
        """("ok", the child's answer) or ("error", what went wrong); the child is joined."""
        try:
            status, value = self._result_in.recv()
        except EOFError:
            status, value = "error", f"the process exited with code {self.process.exitcode}"
        self.process.join()
        self.process = None
        return status, value

    def stop(self) -> None:
        """End the child now unless it has finished (idempotent)."""
        if self.process is None:
            return
        for end in (self._parts_out, self._result_in):
            end.close()
        if self.process.is_alive():
            self.process.kill()  # it holds nothing but files in the staging folder, removed next
        self.process.join()
        self.process = None


class PlotProcess(SideProcess):
    """The PNG plots, drawn in a process of their own as the stages are computed.

    The child imports matplotlib while this process computes the trial, on the other core;
    :meth:`send_stages` passes it stages as they are computed and it draws each figure as soon
    as its stages are there (:func:`pipeline.plots.draw_missing`: the same files as one
    ``plot_all``), making what it can ahead while it waits (:func:`pipeline.plots.ahead_of_time`);
    :meth:`draw` passes the rest; :meth:`wait` returns the paths, a failure in the child raised
    as an UnloaderError with its message. Without ``fork``, or with stages that cannot be
    pickled, the plots are drawn here (:meth:`draw`).

    One process, not two each drawing half: on the 2-core machine the second one's imports
    slow the trial's computation as much as it saves on the plots, and under load it loses.
    """

    figures = None
    out_dir = None

    def prepare(self) -> None:
        import pipeline.plots  # noqa: F401 - matplotlib, while the first stages are computed

        self._stages: dict = {}
        self._drawn: dict = {}

    def session(self):
        from pipeline.plots import _drawing

        return _drawing()

    def ahead(self) -> list:
        from pipeline.plots import ahead_of_time

        return ahead_of_time()

    def handle(self, part) -> None:
        from pipeline.plots import draw_missing

        stages, out_dir = part
        self._stages.update(stages)
        self._out = out_dir
        draw_missing(self._stages, out_dir, self._drawn)

    def answer(self):
        from pipeline.plots import draw_missing

        return [str(p) for p in draw_missing(self._stages, self._out, self._drawn)]

    def send_stages(self, stages: dict, out_dir: Path, *, last: bool = False) -> bool:
        """Pass the stages of ``stages`` the child does not have yet (by identity)."""
        new = {name: stage for name, stage in stages.items() if self._sent.get(name) is not stage}
        if not self.send((new, out_dir), last=last):
            return False
        self._sent.update(new)
        return True

    def draw(self, stages: dict, out_dir: Path) -> None:
        """Draw every plot of ``stages`` into ``out_dir`` (in the child when there is one)."""
        self.out_dir = out_dir
        if not self.send_stages(stages, out_dir, last=True):
            from pipeline.plots import plot_all

            self.stop()
            self.figures = plot_all(stages, out_dir)

    def wait(self) -> list[Path]:
        if self.figures is not None:
            return self.figures
        status, value = self.result()
        if status != "ok":
            raise UnloaderError(f"plots in {self.out_dir}: {value}")
        self.figures = [Path(p) for p in value]
        return self.figures


class PageProcess(SideProcess):
    """The report page, written by a process of its own that gets ready while the last stages
    are computed (:func:`pipeline.report.trial.warm_up_trial_report`: the playback's modules, the
    display model and its meshes of ``spec.model``), then writes the page of the results file
    it is sent, as :func:`pipeline.report.write_trial_report` does here. The run forks it once
    the contact stage is done: it then has that stage's modules (trimesh, scipy) already. It runs
    at a lower priority (:data:`NICENESS`): on a busy machine the computation and the plots,
    which finish later, get the processor first. :meth:`wait` returns
    (path, size), or None when the child did not write it (it failed, it is not there): the
    caller then writes the page itself, so an error is raised as it would be without the child."""

    NICENESS = 5  # below the run's and the plots' processes, whose work ends the run later

    def __init__(self, model: str, side: str) -> None:
        self._model, self._side = model, side
        super().__init__()

    def prepare(self) -> None:
        import os

        from pipeline.report.trial import warm_up_trial_report

        if hasattr(os, "nice"):
            os.nice(self.NICENESS)
        try:
            warm_up_trial_report(self._model, self._side)
        except Exception as error:  # noqa: BLE001 - the page itself will say what is wrong
            log.debug("report page warm-up: %s", error)

    def handle(self, part) -> None:
        from pipeline.report import write_trial_report

        path, size = write_trial_report(part)
        self._written = (str(path), size)

    def answer(self):
        return self._written

    def write(self, h5_path: Path) -> bool:
        """Ask the child to write the page of ``h5_path`` (beside it); False without a child."""
        return self.send(Path(h5_path), last=True)

    def wait(self) -> tuple[Path, int] | None:
        if self.process is None:
            return None
        status, value = self.result()
        if status != "ok":
            log.debug("report page process: %s; the page is written here", value)
            return None
        return Path(value[0]), int(value[1])
