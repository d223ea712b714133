"""The planner worker: a child process (default) or a thread that turns PlanJobs into PlanResults.

Both kinds share one interface (`submit`, `poll`, `alive`, `restart`, `close`); the control loop
only ever polls, so it never waits on the planner. The process kind talks over a pipe (a job is
~40 KB of history, a result ~1.6 KB of plan targets a frame; pickling both is a memory copy),
through two threads of the loop's process so that the loop never blocks on it; the
thread kind keeps the planner's work inside onnxruntime and numpy, but the parts of planning that
run Python bytecode hold the interpreter lock against the loop (compare the two with
`benchmarks/node_performance.py --parts modes`).
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import queue
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from insactor.controller.skill_features import PlanTargets
from insactor.errors import UserError
from insactor.hal.stop_signals import stop_held
from insactor.node.messages import PlanJob, PlanReason, PlanResult
from insactor.node.plan_parts import plan_parts, planned_posture, states_from_joints
from insactor.sim.rotations import heading_angle

READY_TIMEOUT_S = 120.0
"""How long starting a worker may take (spawn, imports, model and text encoder load)."""


class PlannerLike(Protocol):
    """Anything with the planner's `plan(PlanRequest) -> Plan`."""

    def plan(self, request: Any) -> Any: ...


@dataclass(frozen=True)
class PlannerSpec:
    """What a worker builds: the planner model (manifest or folder; None: the default) and the robot
    config (None: the built-in humanoid). Picklable, so a child process can build it too."""

    model_path: Path | None = None
    robot_path: Path | None = None

    def build(self) -> "PlanService":
        """Load the planner and the robot model."""
        from insactor.planners.sampler import Planner

        return PlanService(Planner(self.model_path), self.robot_path)


class PlanService:
    """A loaded planner plus the robot's MuJoCo model: does the whole job of one PlanJob. A robot
    that is not the planner's character (its config has `[retarget]` and other bodies) gets the
    planner's plans retargeted (`planners/retarget.py`): planned from where the robot stands, its
    waypoints scaled into the character's plan, and resampled to the robot's control rate; the
    first plan of a run (`PlanReason.START`, the robot standing still) from the character's standing
    pose, any later one without history (the robot's state is no character state); such a plan has
    no history frames (frame 0 is the tick after the request)."""

    def __init__(self, planner: PlannerLike, robot_path: Path | None = None):
        from insactor.robot import load_robot
        from insactor.sim.model import build_model, model_index

        robot = load_robot(robot_path)
        self.robot = robot
        self.fall = robot.fall
        self.planner = planner
        self.model = build_model(robot)
        self.index = model_index(self.model, robot)
        self.retargeter = None
        planner_layout = getattr(planner, "layout", None)
        if robot.retarget is not None and planner_layout is not None and planner_layout != self.index.layout.state:
            from insactor.planners.retarget import Retargeter

            self.retargeter = Retargeter(robot, self.model)

    def run(self, job: PlanJob) -> PlanResult:
        """History states, the plan, its parts; a planning UserError becomes `error`."""
        from insactor.planners.sampler import PlanRequest

        t0 = time.perf_counter()
        history = states_from_joints(self.model, self.index, job.history_qpos, job.history_qvel)
        if self.retargeter is None:
            request = PlanRequest(job.text, job.waypoints_xy, history, seed=job.seed, ddim_steps=job.ddim_steps)
        else:
            root_xy, root_yaw = history[-1, :2], float(heading_angle(history[-1, 3:7]))
            waypoints = self.retargeter.plan_waypoints(job.waypoints_xy, root_xy, root_yaw)
            standing = self.retargeter.character_standing_state[None] if job.reason is PlanReason.START else None
            request = PlanRequest(job.text, waypoints, standing, seed=job.seed, ddim_steps=job.ddim_steps)
        try:
            plan = self.planner.plan(request)
        except UserError as exc:
            return PlanResult(job.plan_id, job.request_tick, job.reason, job.text, job.waypoints_xy, None, None, 0, (), (),
                              (time.perf_counter() - t0) * 1e3, error=str(exc))
        states = np.asarray(plan.states, dtype=float)
        history_frames, errors = plan.history_frames, tuple(plan.waypoint_errors_m)
        if self.retargeter is not None:
            states = self.retargeter.onto_robot(states, plan.fps, root_xy, root_yaw, self.robot.control_hz).states
            history_frames, errors = 0, tuple(e * self.retargeter.scale for e in errors)
        return PlanResult(
            plan_id=job.plan_id, request_tick=job.request_tick, reason=job.reason, text=plan.text,
            waypoints_xy=job.waypoints_xy, states=states, targets=PlanTargets(plan_parts(self.model, self.index, states)),
            history_frames=history_frames, waypoint_errors_m=errors,
            unknown_words=tuple(plan.unknown_words), planner_ms=(time.perf_counter() - t0) * 1e3,
            posture=planned_posture(self.index, states, self.fall),
        )


PLANNER_NICE = 10
"""The worker runs this much nicer than normal, below the control loop."""


def lower_priority() -> None:
    """Normal scheduling (a child inherits the loop's SCHED_FIFO when restarted after it was set), niced."""
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError:
        pass
    os.nice(PLANNER_NICE)


@dataclass(frozen=True)
class StartFailure:
    """What a worker sends instead of "ready" when it cannot build its planner: the error in one line."""

    error: str


def serve(conn, spec: PlannerSpec) -> None:
    """Child process main: lower priority, build, say ready (or why not), then answer jobs until a
    None job or a closed pipe. A terminal's Ctrl-C (or a hang-up) reaches the whole process group;
    the loop's process owns the stop and closes this worker, so the child ignores both."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    lower_priority()
    try:
        service = spec.build()
    except Exception as exc:  # any failure to load goes to the loop as one line, not a child's traceback
        conn.send(StartFailure(str(exc) if isinstance(exc, UserError) else f"{type(exc).__name__}: {exc}"))
        return
    conn.send("ready")
    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        if job is None:
            return
        conn.send(dataclasses.replace(service.run(job), states=None))


class ProcessPlanner:
    """The planner in a spawned child process (its own interpreter, so no lock shared with the loop).
    Two threads of the loop's process move jobs and results through the pipe, so the loop never
    waits on it: a pipe holds 64 KB, a job is ~40 KB and a result ~300 KB, and a worker starved of
    CPU would otherwise block the loop's send, or its receive of a half-written result (a 1.7 s
    stall in a soak while other jobs starved the niced worker)."""

    kind = "process"

    def __init__(self, spec: PlannerSpec = PlannerSpec()):
        self.spec = spec
        self._ctx = multiprocessing.get_context("spawn")
        self.process = None
        self.conn = None
        self._outbox: queue.SimpleQueue = queue.SimpleQueue()
        self._inbox: queue.Queue = queue.Queue()
        self._threads: list[threading.Thread] = []

    def start(self, wait: bool = True) -> None:
        """Start the child; with `wait`, block until its planner is loaded (jobs sent before that
        wait in the pipe). A stop signal arriving while the child is spawned is handled once it has
        its start-up data (a signal that interrupted the write would leave it a truncated pickle)."""
        self.conn, child = self._ctx.Pipe()
        self.process = self._ctx.Process(target=serve, args=(child, self.spec), daemon=True, name="insactor-planner")
        with stop_held():
            self.process.start()
            child.close()
        if wait:
            if not self.conn.poll(READY_TIMEOUT_S):
                raise UserError(f"planner worker did not start within {READY_TIMEOUT_S:g} s")
            try:
                message = self.conn.recv()
            except EOFError:
                raise UserError(f"planner worker exited while starting (exit code {self.process.exitcode})") from None
            if isinstance(message, StartFailure):
                raise UserError(f"the planner worker could not load the planner: {message.error}")
            if message != "ready":
                raise UserError(f"planner worker sent {message!r} instead of ready")
        self._outbox, self._inbox = queue.SimpleQueue(), queue.Queue()
        self._threads = [
            threading.Thread(target=_send_jobs, args=(self.conn, self._outbox), daemon=True, name="insactor-planner-send"),
            threading.Thread(target=_receive_results, args=(self.conn, self._inbox), daemon=True, name="insactor-planner-receive"),
        ]
        for thread in self._threads:
            thread.start()

    def submit(self, job: PlanJob | None) -> None:
        """Queue a job for the sender thread (None stops the worker); never waits on the pipe."""
        self._outbox.put(job)

    def poll(self) -> list[PlanResult]:
        """Finished results, without waiting."""
        out = []
        while True:
            try:
                message = self._inbox.get_nowait()
            except queue.Empty:
                return out
            if isinstance(message, PlanResult):
                out.append(message)

    def wait(self, timeout_s: float) -> bool:
        """Block up to timeout_s for a result to be ready (headless runs only)."""
        deadline = time.monotonic() + timeout_s
        with self._inbox.not_empty:
            while not any(isinstance(m, PlanResult) for m in self._inbox.queue):
                left = deadline - time.monotonic()
                if left <= 0 or not self._threads[1].is_alive():
                    return False
                self._inbox.not_empty.wait(min(left, 0.05))
            return True

    def alive(self) -> bool:
        """Whether the worker process runs."""
        return self.process is not None and self.process.is_alive()

    @property
    def pid(self) -> int | None:
        """The worker's process id."""
        return self.process.pid if self.process is not None else None

    def restart(self) -> None:
        """A fresh worker after a crash, without waiting for it to load (the loop keeps its deadlines)."""
        self.close()
        self.start(wait=False)

    def close(self) -> None:
        """Stop the worker and the pipe's threads."""
        if self.process is None:
            return
        if self.process.is_alive():
            self.submit(None)
            self.process.join(2.0)
            if self.process.is_alive():
                self.process.kill()
                self.process.join(2.0)
        self._outbox.put(None)
        for thread in self._threads:
            thread.join(2.0)
        self.conn.close()
        self.process = None


def _send_jobs(conn, outbox: queue.SimpleQueue) -> None:
    """Sender thread: jobs from `outbox` into the pipe until a None (sent on: it stops the worker) or a broken pipe."""
    while True:
        job = outbox.get()
        try:
            conn.send(job)
        except (BrokenPipeError, OSError):
            return
        if job is None:
            return


def _receive_results(conn, inbox: queue.Queue) -> None:
    """Receiver thread: every message of the pipe into `inbox` until the worker's end closes."""
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        inbox.put(message)


class ThreadPlanner:
    """The planner on a thread of the control process; `spec` is anything with `build() -> PlanService`."""

    kind = "thread"

    def __init__(self, spec: Any = PlannerSpec()):
        self.spec = spec
        self.thread: threading.Thread | None = None
        self.service: PlanService | None = None
        self.error: BaseException | None = None

    def start(self) -> None:
        """Load the planner (once) and start the worker thread."""
        if self.service is None:
            self.service = self.spec.build()
        self.jobs: queue.SimpleQueue = queue.SimpleQueue()
        self.results: queue.SimpleQueue = queue.SimpleQueue()
        self.error = None
        self.thread = threading.Thread(target=self._serve, daemon=True, name="insactor-planner")
        self.thread.start()

    def _serve(self) -> None:
        while True:
            job = self.jobs.get()
            if job is None:
                return
            try:
                self.results.put(self.service.run(job))
            except Exception as exc:  # a crash of the planner: the loop sees a dead worker and restarts it
                self.error = exc
                return

    def submit(self, job: PlanJob) -> None:
        """Queue a job."""
        self.jobs.put(job)

    def poll(self) -> list[PlanResult]:
        """Finished results, without waiting."""
        out = []
        while True:
            try:
                out.append(self.results.get_nowait())
            except queue.Empty:
                return out

    def wait(self, timeout_s: float) -> bool:
        """Block up to timeout_s for a result (headless runs only)."""
        end = time.perf_counter() + timeout_s
        while self.results.empty() and self.alive() and time.perf_counter() < end:
            time.sleep(0.001)
        return not self.results.empty()

    def alive(self) -> bool:
        """Whether the worker thread runs."""
        return self.thread is not None and self.thread.is_alive()

    pid = None

    def restart(self) -> None:
        """A fresh worker thread (the loaded planner is kept)."""
        self.close()
        self.start()

    def close(self) -> None:
        """Stop the worker thread."""
        if self.thread is not None and self.thread.is_alive():
            self.jobs.put(None)
            self.thread.join(2.0)
        self.thread = None


def make_planner(mode: str, spec: PlannerSpec) -> ProcessPlanner | ThreadPlanner:
    """The worker of `mode` ("process" or "thread") for `spec`."""
    return ProcessPlanner(spec) if mode == "process" else ThreadPlanner(spec)
