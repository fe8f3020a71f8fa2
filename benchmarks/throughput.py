"""Throughput of gaitlab's population evaluation against the engines' own limits (issue 6).

    python benchmarks/throughput.py                 # full benchmark, writes docs/performance.md
    python benchmarks/throughput.py --quick --out - # a small one (~30 s), table on stdout only (CI runs it)

Every comparison is made in one run, on the same compiled model, timestep and population, with the
measurements interleaved (limit, gaitlab, limit, gaitlab, ...) so that load from other processes on
the machine hits both sides alike; the table reports medians over the repeats and the median of the
per-repeat ratios.

* **MuJoCo limit**: one ``mujoco.rollout`` call of the precomputed controls of the whole population on
  every core (its own thread pool, output arrays preallocated, the state and sensor data it returns
  by default). **gaitlab**: ``Evaluator(params)`` on the ``threads`` executor: controller targets in
  numpy, defects, rollout, Rollout assembly from the sensors, fitness, failure reasons and the
  generation's metrics record.
* **PyBullet limit** ("bare"): the least Python that the robot's servo law allows. The backend must
  apply our explicit PD with TORQUE_CONTROL (docs/robot.md), so per physics step the bare loop reads the
  joint states, computes ``clip(kp (q* - q) - kv dq)`` and applies it, then calls ``stepSimulation``;
  targets are precomputed, nothing is recorded, no Rollout is built, no fitness. It runs in the same
  number of processes as gaitlab's ``processes`` executor, on the same chunks of the population. The
  share of its time spent inside ``stepSimulation`` is reported too (the engine alone).
* **Drake limit** ("bare"): the same compiled plant and the same precomputed controls in as many spawned
  processes as gaitlab's ``processes`` workers, on the same chunks: per control step the desired angles into
  the PD actuators' input port and ``Simulator.AdvanceTo``, nothing recorded (skipped without pydrake).
* Peak memory: the peak resident set (VmHWM) of a fresh process (MuJoCo: the evaluating process;
  PyBullet: the largest worker) that evaluates the population, measured in a subprocess so the limits'
  buffers do not count.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
STUDY_EVALS_PER_S = 1.0  # the CoppeliaSim study: about one 10 s gait per second of wall time


# ------------------------------------------------------------------------------------ helpers
def cores() -> int:
    from gaitlab.engine.executors import available_cores

    return available_cores()


def machine() -> dict:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    from gaitlab.runs.store import versions

    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f"{kb / 2**20:.1f} GiB"
    except (OSError, ValueError, IndexError):
        pass
    return {"nproc": cores(), "cpu": cpu, "memory": mem, "platform": platform.platform(), **versions()}


def population(ctrl, n: int, seed: int = 0) -> np.ndarray:
    """Half random gaits, half mutants of the tripod preset (both walkers and fallers, as in a search)."""
    rng = np.random.default_rng(seed)
    params = ctrl.space.sample(rng, n)
    tripod = ctrl.preset("tripod")
    k = n // 2
    noise = rng.normal(0.0, 0.05, size=(k, tripod.size)) * (ctrl.space.high - ctrl.space.low)
    params[:k] = ctrl.space.clip(tripod + noise)
    return params


def generation_record(result) -> dict:
    """What the runner computes from a batch besides the scores (the "metrics" of a generation)."""
    s = result.scores
    return {"best": float(np.max(s)), "mean": float(np.mean(s)), "min": float(np.min(s)),
            "flipped": sum(f == "flipped" for f in result.failures),
            "unstable": sum(f == "unstable" for f in result.failures)}


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


_TICK = os.sysconf("SC_CLK_TCK")


def proc_cpu(pid: int) -> float:
    """CPU seconds (user + system) a process has used, from /proc (no psutil needed)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _TICK


def timed_cpu(fn, pids=()) -> tuple[float, float]:
    """(wall seconds, CPU seconds of this process and of the processes ``pids``) of ``fn()``.

    CPU time is what the work costs; wall time also holds the waits for cores taken by other processes.
    """
    c0 = time.process_time() + sum(proc_cpu(p) for p in pids)
    t0 = time.perf_counter()
    fn()
    wall = time.perf_counter() - t0
    return wall, time.process_time() + sum(proc_cpu(p) for p in pids) - c0



def paired_timings(bare, gaitlab, pids: dict, repeats: int) -> tuple[dict, dict, list]:
    """Wall and CPU seconds [s] of ``repeats`` paired calls of ``bare()`` and ``gaitlab()`` (their order swapped
    every other repeat), each CPU time summed over its pool's ``pids``, and the load average before and after
    each repeat: ({"bare": [...], "gaitlab": [...]}, the same for CPU, loads)."""
    t: dict[str, list[float]] = {"bare": [], "gaitlab": []}
    cpu: dict[str, list[float]] = {"bare": [], "gaitlab": []}
    loads = [load()]
    for r in range(repeats):
        order = [("bare", bare), ("gaitlab", gaitlab)]
        for name, fn in order if r % 2 == 0 else order[::-1]:
            wall, c = timed_cpu(fn, pids[name])
            t[name].append(wall)
            cpu[name].append(c)
        loads.append(load())
    return t, cpu, loads

def pool_pids(pool) -> list[int]:
    """Worker pids of a concurrent.futures ProcessPoolExecutor (benchmark only: a private attribute)."""
    return list(pool._processes or {})


def med(xs) -> float:
    return float(statistics.median(xs))


def load() -> float:
    return os.getloadavg()[0]


# ------------------------------------------------------------------------------------ MuJoCo
def episode_recipe(backend: str, backend_config: dict, robot, duration: float):
    """What worker processes build their episode from: an ``EpisodeSpec`` (round two on), or the
    ``EvalRecipe`` of round one, so that ``benchmarks/revisions.py`` can run this script against an older
    checkout of gaitlab."""
    try:
        from gaitlab.engine.episode import EpisodeSpec
    except ImportError:  # round one
        from gaitlab.engine.executors import EvalRecipe

        return EvalRecipe(backend=backend, backend_config=backend_config, robot=robot, duration=duration)
    return EpisodeSpec(backend=backend, backend_config=backend_config, robot=robot.name, duration=duration)


def bench_mujoco(pop: int, duration: float, repeats: int) -> dict:
    import mujoco
    from mujoco import rollout as mj_rollout

    from gaitlab.backends.mujoco import MujocoBackend
    from gaitlab.controllers.sincos import SinCosController
    from gaitlab.engine.evaluate import Evaluator
    from gaitlab.fitnesses.distance import DistanceFitness
    from gaitlab.robots import hexapod

    n_cores = cores()
    robot = hexapod()
    ctrl = SinCosController(robot)
    params = population(ctrl, pop)
    be_all, be_one = MujocoBackend({"threads": n_cores}), MujocoBackend({"threads": 1})
    model = be_all.build(robot)  # one compiled model for everything below
    fitness = DistanceFitness()
    ev_all = Evaluator(be_all, model, ctrl, fitness, duration)
    ev_one = Evaluator(be_one, model, ctrl, fitness, duration)
    n_sub = be_all.substeps(ev_all.control_dt)

    controls = np.repeat(ev_all.targets(params)[:, :, robot.joint_present], n_sub, axis=1)  # precomputed
    # plus one step, as the backend plays it: MuJoCo computes the sensors of step i from the state before
    # it, so the state after the last of T n_sub steps is read at sensor index T n_sub
    controls = np.ascontiguousarray(np.concatenate([controls, controls[:, -1:]], axis=1))
    b, n_steps, _ = controls.shape
    initial = np.tile(model.initial_state, (b, 1))
    state = np.empty((b, n_steps, model.initial_state.size))
    sens = np.empty((b, n_steps, model.model.nsensordata))
    pool = mj_rollout.Rollout(nthread=n_cores)
    datas = [mujoco.MjData(model.model) for _ in range(n_cores)]

    def limit_all():
        pool.rollout(model.model, datas, initial, controls, state=state, sensordata=sens)

    def limit_one():
        mj_rollout.rollout(model.model, datas[0], initial, controls, state=state, sensordata=sens)

    def gaitlab_all():
        generation_record(ev_all(params))

    def gaitlab_one():
        generation_record(ev_one(params))

    # the rollouts agree with the limit's (same model, same controls): the base position at the end of
    # the episode is the sensor reading after the last step
    check = ev_all(params[:2])
    limit_all()
    got, want = check.rollout.base_pos[:, -1], sens[:2, -1, model.layout["base_pos"]]
    if not np.array_equal(got, want):
        raise SystemExit(f"MuJoCo sanity check failed: gaitlab's final base positions {got.tolist()} differ "
                         f"from the bare mujoco.rollout's {want.tolist()}")

    gaitlab_all()  # warm-up: threads, MjData, page faults
    limit_all()
    t: dict[str, list[float]] = {"limit": [], "gaitlab": [], "limit_1": [], "gaitlab_1": []}
    cpu: dict[str, list[float]] = {k: [] for k in t}
    loads = [load()]
    for r in range(repeats):
        order = [("limit", limit_all), ("gaitlab", gaitlab_all), ("limit_1", limit_one), ("gaitlab_1", gaitlab_one)]
        if r % 2:  # alternate who goes first
            order = [order[1], order[0], order[3], order[2]]
        for name, fn in order:
            wall, c = timed_cpu(fn)
            t[name].append(wall)
            cpu[name].append(c)
        loads.append(load())
    pool.close()
    be_all.close()
    be_one.close()
    steps = b * n_steps
    return {
        "pop": b, "duration": duration, "physics_steps": steps, "cores": n_cores, "repeats": repeats,
        "limit_s": med(t["limit"]), "gaitlab_s": med(t["gaitlab"]),
        "limit_1_s": med(t["limit_1"]), "gaitlab_1_s": med(t["gaitlab_1"]),
        "ratio": med([a / g for a, g in zip(t["limit"], t["gaitlab"])]),
        "ratio_1": med([a / g for a, g in zip(t["limit_1"], t["gaitlab_1"])]),
        "scaling": med([g1 / g for g1, g in zip(t["gaitlab_1"], t["gaitlab"])]),
        "limit_scaling": med([a1 / a for a1, a in zip(t["limit_1"], t["limit"])]),
        "cpu_ratio": med([a / g for a, g in zip(cpu["limit"], cpu["gaitlab"])]),
        "cpu_ratio_1": med([a / g for a, g in zip(cpu["limit_1"], cpu["gaitlab_1"])]),
        "times": t, "cpu": cpu, "load": loads,
    }


# ------------------------------------------------------------------------------------ PyBullet
_BARE: dict = {}


def _bare_init(backend_config: dict) -> None:
    from gaitlab.backends.pybullet import PybulletBackend
    from gaitlab.robots import hexapod

    be = PybulletBackend(backend_config)
    _BARE["backend"], _BARE["model"] = be, be.build(hexapod())


def _bare_chunk(task) -> tuple[int, float, float]:
    """The bare loop over one chunk of precomputed targets (b, T, J) -> (physics steps, seconds, seconds
    inside stepSimulation)."""
    targets, n_sub = task
    be, m = _BARE["backend"], _BARE["model"]
    p, cid = be._p, be._client
    body, joints = m.body, m.joints
    servos = list(zip(m.kp.tolist(), m.kv.tolist(), m.tau_max.tolist()))
    mode, get_states, set_motors, step = p.TORQUE_CONTROL, p.getJointStates, p.setJointMotorControlArray, p.stepSimulation
    clock = time.perf_counter
    in_step = 0.0
    t0 = clock()
    for ep in targets:
        be.reset(m)
        states = get_states(body, joints, physicsClientId=cid)
        for target in ep.tolist():
            for _ in range(n_sub):
                tau = []
                for (q, dq, _, _), q_star, (kp, kv, tmax) in zip(states, target, servos):
                    f = kp * (q_star - q) - kv * dq
                    tau.append(tmax if f > tmax else -tmax if f < -tmax else f)
                set_motors(body, joints, mode, forces=tau, physicsClientId=cid)
                s = clock()
                step(physicsClientId=cid)
                in_step += clock() - s
                states = get_states(body, joints, physicsClientId=cid)
    return targets.shape[0] * targets.shape[1] * n_sub, clock() - t0, in_step


def _ping(_):
    return os.getpid()


def _bench_pybullet_workers(n, ctx, backend_config, recipe, params, targets, n_sub, repeats) -> dict:
    from gaitlab.engine.executors import ProcessExecutor

    pop = params.shape[0]
    bare_pool = ProcessPoolExecutor(n, mp_context=ctx, initializer=_bare_init, initargs=(backend_config,))
    list(bare_pool.map(_ping, range(4 * n)))  # every worker started and built
    executor = ProcessExecutor(workers=n).bind(recipe)
    chunks = [(np.ascontiguousarray(targets[s]), n_sub) for s in executor.chunks(pop)]  # gaitlab's chunks
    startup = timed(lambda: executor.evaluate(params[: 2 * n], 0.1))  # spawn + build the workers
    step_share: list[float] = []

    def bare():
        res = list(bare_pool.map(_bare_chunk, chunks))
        step_share.append(sum(r[2] for r in res) / sum(r[1] for r in res))

    def gaitlab():
        generation_record(executor.evaluate(params))

    pids = {"bare": pool_pids(bare_pool), "gaitlab": pool_pids(executor._pool)}
    assert len(pids["bare"]) == len(pids["gaitlab"]) == n, pids
    t, cpu, loads = paired_timings(bare, gaitlab, pids, repeats)
    executor.close()
    bare_pool.shutdown()
    return {"bare_s": med(t["bare"]), "gaitlab_s": med(t["gaitlab"]),
            "ratio": med([a / g for a, g in zip(t["bare"], t["gaitlab"])]),
            "cpu_ratio": med([a / g for a, g in zip(cpu["bare"], cpu["gaitlab"])]),
            "step_share": med(step_share), "startup_s": startup, "times": t, "cpu": cpu, "load": loads}


def bench_pybullet(pop: int, duration: float, repeats: int, workers: tuple[int, ...]) -> dict:
    import multiprocessing

    from gaitlab.backends.pybullet import PybulletBackend
    from gaitlab.controllers.sincos import SinCosController
    from gaitlab.engine.evaluate import Evaluator
    from gaitlab.fitnesses.distance import DistanceFitness
    from gaitlab.robots import hexapod

    robot = hexapod()
    ctrl = SinCosController(robot)
    params = population(ctrl, pop)
    backend_config = {}  # defaults: 2 ms, 50 solver iterations (the same for the bare loop and gaitlab)
    with PybulletBackend(backend_config) as be:
        ev = Evaluator(be, be.build(robot), ctrl, DistanceFitness(), duration)
        targets = ev.targets(params)[:, :, robot.joint_present]
        n_sub = be.substeps(ev.control_dt)
    recipe = episode_recipe("pybullet", backend_config, robot, duration)
    ctx = multiprocessing.get_context("spawn")
    out: dict = {"pop": pop, "duration": duration, "physics_steps": int(targets.shape[0] * targets.shape[1] * n_sub),
                 "repeats": repeats}
    for n in workers:
        out[n] = _bench_pybullet_workers(n, ctx, backend_config, recipe, params, targets, n_sub, repeats)
    if len(workers) > 1:
        lo, hi = min(workers), max(workers)
        out["scaling"] = med([a / b for a, b in zip(out[lo]["times"]["gaitlab"], out[hi]["times"]["gaitlab"])])
        out["bare_scaling"] = med([a / b for a, b in zip(out[lo]["times"]["bare"], out[hi]["times"]["bare"])])
    return out


# ------------------------------------------------------------------------------------ Drake
_DRAKE: dict = {}


def _drake_init(backend_config: dict) -> None:
    from gaitlab.backends.drake import DrakeBackend
    from gaitlab.robots import hexapod

    be = DrakeBackend(backend_config)
    model = be.build(hexapod())
    if not np.array_equal(model.tau_index, np.arange(model.n_actuators)):
        raise RuntimeError("the bare Drake loop needs every joint actuated, in RobotSpec order")
    _DRAKE["backend"], _DRAKE["model"] = be, model


def _drake_bare_chunk(task) -> tuple[int, float, list]:
    """The bare Drake loop over one chunk of precomputed targets (b, T, J) -> (physics steps, seconds, final
    base positions (b, 3)): per episode the initial state, then per control step the desired angles into the
    PD actuators' input port and ``Simulator.AdvanceTo``; nothing recorded, no Rollout, no fitness."""
    targets, n_sub = task
    be, m = _DRAKE["backend"], _DRAKE["model"]
    h = be.config.timestep
    plant, pc, sim, context, initial = m.plant, m.plant_context, m.simulator, m.context, m.initial
    port = plant.get_desired_state_input_port(m.instance)
    nu = m.n_actuators
    xd = np.zeros(2 * nu)  # desired angles, then desired speeds (zero)
    final = []
    t0 = time.perf_counter()
    for ep in targets:
        context.SetTimeStateAndParametersFrom(initial)
        port.FixValue(pc, xd)
        sim.Initialize()
        for k, q in enumerate(ep):
            xd[:nu] = q
            port.FixValue(pc, xd)
            sim.AdvanceTo((k + 1) * n_sub * h)
        final.append(plant.GetPositions(pc)[m.base_q + 4:m.base_q + 7].tolist())
    return targets.shape[0] * targets.shape[1] * n_sub, time.perf_counter() - t0, final


def bench_drake(pop: int, duration: float, repeats: int, workers: int) -> dict | None:
    """A gaitlab Drake generation (``processes`` executor, ``workers`` workers) against the bare Drake loop
    of the same plant and the same precomputed controls in as many processes, on the same chunks,
    interleaved. None when pydrake is not installed."""
    import importlib.metadata
    import importlib.util
    import multiprocessing

    if importlib.util.find_spec("pydrake") is None:
        return None
    from gaitlab.backends.drake import DrakeBackend
    from gaitlab.controllers.sincos import SinCosController
    from gaitlab.engine.evaluate import Evaluator
    from gaitlab.engine.executors import ProcessExecutor
    from gaitlab.fitnesses.distance import DistanceFitness
    from gaitlab.robots import hexapod

    robot = hexapod()
    ctrl = SinCosController(robot)
    params = population(ctrl, pop)
    backend_config = {}  # defaults: point contact, SAP, 2 ms (the same for the bare loop and gaitlab)
    with DrakeBackend(backend_config) as be:
        ev = Evaluator(be, be.build(robot), ctrl, DistanceFitness(), duration)
        targets = ev.targets(params)[:, :, robot.joint_present]
        n_sub = be.substeps(ev.control_dt)
    ctx = multiprocessing.get_context("spawn")
    bare_pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_drake_init, initargs=(backend_config,))
    list(bare_pool.map(_ping, range(4 * workers)))  # every worker started and built
    executor = ProcessExecutor(workers=workers).bind(episode_recipe("drake", backend_config, robot, duration))
    chunks = [(np.ascontiguousarray(targets[c]), n_sub) for c in executor.chunks(pop)]  # gaitlab's chunks
    startup = timed(lambda: executor.evaluate(params[: 2 * workers], 0.1))  # spawn + build the workers

    # the same episodes: gaitlab's final base positions are the bare loop's
    res = executor.evaluate(params)
    bare_final = np.array([f for r in bare_pool.map(_drake_bare_chunk, chunks) for f in r[2]])
    if not np.array_equal(res.rollout.base_pos[:, -1], bare_final):
        raise SystemExit(f"Drake sanity check failed: gaitlab's final base positions {res.rollout.base_pos[:2, -1]} "
                         f"differ from the bare loop's {bare_final[:2]}")

    def bare():
        list(bare_pool.map(_drake_bare_chunk, chunks))

    def gaitlab():
        generation_record(executor.evaluate(params))

    pids = {"bare": pool_pids(bare_pool), "gaitlab": pool_pids(executor._pool)}
    t, cpu, loads = paired_timings(bare, gaitlab, pids, repeats)
    executor.close()
    bare_pool.shutdown()
    return {"pop": pop, "duration": duration, "workers": workers, "repeats": repeats,
            "physics_steps": int(targets.shape[0] * targets.shape[1] * n_sub), "drake": importlib.metadata.version("drake"),
            "bare_s": med(t["bare"]), "gaitlab_s": med(t["gaitlab"]),
            "ratio": med([a / g for a, g in zip(t["bare"], t["gaitlab"])]),
            "cpu_ratio": med([a / g for a, g in zip(cpu["bare"], cpu["gaitlab"])]),
            "startup_s": startup, "times": t, "cpu": cpu, "load": loads}


def drake_rows(dk: dict) -> list[tuple[str, str, str, str, str]]:
    """The Drake rows of the results table (same columns as :func:`report`'s)."""
    steps, n = dk["physics_steps"], dk["workers"]
    ok = "met" if dk["ratio"] >= 0.85 else "**missed**"
    return [
        (f"Drake bare loop (PD actuator input, `Simulator.AdvanceTo`), {n} processes", f"{dk['bare_s']:.2f} s",
         f"{steps / dk['bare_s'] / 1e3:.1f}k steps/s, {dk['pop'] / dk['bare_s']:.2f} evals/s", "", ""),
        (f"Drake gaitlab, `processes` executor, {n} workers", f"{dk['gaitlab_s']:.2f} s",
         f"{steps / dk['gaitlab_s'] / 1e3:.1f}k steps/s, {dk['pop'] / dk['gaitlab_s']:.2f} evals/s",
         f"**{100 * dk['ratio']:.0f} %** / {100 * dk['cpu_ratio']:.0f} %", f">= 85 %: {ok}"),
    ]


def drake_line(dk: dict | None) -> str:
    if dk is None:
        return "drake: skipped (pydrake is not installed: pip install 'gaitlab[drake]')"
    return (f"drake {dk['drake']}: a gaitlab generation (pop {dk['pop']}, {dk['duration']:g} s episodes, "
            f"{dk['workers']} workers) at {100 * dk['ratio']:.0f} % of the bare Drake loop's speed (wall time; "
            f"{100 * dk['cpu_ratio']:.0f} % in CPU time): gaitlab {dk['gaitlab_s']:.2f} s, bare {dk['bare_s']:.2f} s")


# ------------------------------------------------------------------------------------ memory
def peak_rss_mb(pid: int | str = "self") -> float:
    """Peak resident memory of a process [MB] (VmHWM). Not ``ru_maxrss``: Linux carries that over from the
    parent through fork and exec, so a fresh child would report the parent's size."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmHWM in /proc/PID/status")


def _memory_child(engine: str, pop: int, duration: float) -> dict:
    """Run in a fresh process: evaluate a population once, report peak resident memory [MB]."""
    from gaitlab.controllers.sincos import SinCosController
    from gaitlab.engine.evaluate import Evaluator
    from gaitlab.fitnesses.distance import DistanceFitness
    from gaitlab.robots import hexapod

    robot = hexapod()
    ctrl = SinCosController(robot)
    params = population(ctrl, pop)
    if engine == "mujoco":
        from gaitlab.backends.mujoco import MujocoBackend

        with MujocoBackend() as be:
            ev = Evaluator(be, be.build(robot), ctrl, DistanceFitness(), duration)
            ev(params[:2], 0.1)
            before = peak_rss_mb()
            generation_record(ev(params))
            return {"engine": engine, "worker_mb": peak_rss_mb(), "before_eval_mb": before}
    from gaitlab.engine.executors import ProcessExecutor

    recipe = episode_recipe("pybullet", {}, robot, duration)
    with ProcessExecutor(workers=cores()).bind(recipe) as ex:
        generation_record(ex.evaluate(params))
        workers = [peak_rss_mb(pid) for pid in pool_pids(ex._pool)]
    return {"engine": engine, "worker_mb": max(workers), "workers_mb": workers, "parent_mb": peak_rss_mb()}


def bench_memory(engine: str, pop: int, duration: float) -> dict:
    proc = subprocess.run([sys.executable, __file__, "--memory-child", engine, "--pop", str(pop),
                           "--duration", str(duration)], capture_output=True, text=True, cwd=ROOT, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr)
    return json.loads(proc.stdout.strip().splitlines()[-1])


# ------------------------------------------------------------------------------------ GA run
def bench_ga(generations: int, pop: int, duration: float) -> dict:
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.lifecycle import start_run

    cfg = RunConfig(backend="mujoco", optimizer="ga", optimizer_config={"pop_size": pop}, generations=generations,
                    duration=duration, seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = start_run(cfg, out=Path(tmp) / "run")
        wall = time.perf_counter() - t0
        metrics = [json.loads(line) for line in (Path(tmp) / "run" / "metrics.jsonl").read_text().splitlines()]
    evals = result.evaluations
    simulated = sum(m["duration_s"] * pop for m in metrics)
    return {"generations": result.generations, "pop": pop, "duration": duration, "wall_s": wall,
            "evaluations": evals, "evals_per_s": evals / wall, "simulated_s": simulated,
            "study_ratio": evals / wall / STUDY_EVALS_PER_S, "best": result.best_score}


# ------------------------------------------------------------------------------------ report
def report(info: dict, mj: dict, pb: dict, mem: dict, ga: dict, load_start: float, load_end: float,
           dk: dict | None = None) -> str:
    n = mj["cores"]
    pbw = max(k for k in pb if isinstance(k, int))
    pb1 = min(k for k in pb if isinstance(k, int))

    def ok(flag: bool) -> str:
        return "met" if flag else "**missed**"

    def pct(x: float) -> str:
        return f"{100 * x:.0f} %"

    steps_mj, steps_pb = mj["physics_steps"], pb["physics_steps"]
    # (measurement, median wall time, throughput, share of the limit: wall / CPU, target)
    rows = [
        (f"MuJoCo engine limit: `mujoco.rollout` of precomputed controls, {n} threads", f"{mj['limit_s']:.2f} s",
         f"{steps_mj / mj['limit_s'] / 1e3:.0f}k steps/s, {mj['pop'] / mj['limit_s']:.1f} evals/s", "", ""),
        (f"MuJoCo gaitlab, `threads` executor, {n} threads", f"{mj['gaitlab_s']:.2f} s",
         f"{steps_mj / mj['gaitlab_s'] / 1e3:.0f}k steps/s, {mj['pop'] / mj['gaitlab_s']:.1f} evals/s",
         f"**{pct(mj['ratio'])}** / {pct(mj['cpu_ratio'])}", f">= 90 %: {ok(mj['ratio'] >= 0.9)}"),
        ("MuJoCo engine limit, 1 thread", f"{mj['limit_1_s']:.2f} s",
         f"{steps_mj / mj['limit_1_s'] / 1e3:.0f}k steps/s, {mj['pop'] / mj['limit_1_s']:.1f} evals/s", "", ""),
        ("MuJoCo gaitlab, 1 thread", f"{mj['gaitlab_1_s']:.2f} s",
         f"{steps_mj / mj['gaitlab_1_s'] / 1e3:.0f}k steps/s, {mj['pop'] / mj['gaitlab_1_s']:.1f} evals/s",
         f"{pct(mj['ratio_1'])} / {pct(mj['cpu_ratio_1'])}", ""),
        (f"MuJoCo scaling 1 -> {n} cores", "", f"gaitlab **{mj['scaling']:.2f}x**, engine limit "
         f"{mj['limit_scaling']:.2f}x", "", f">= 1.6x: {ok(mj['scaling'] >= 1.6)}"),
        (f"PyBullet bare PD loop, {pbw} processes", f"{pb[pbw]['bare_s']:.2f} s",
         f"{steps_pb / pb[pbw]['bare_s'] / 1e3:.1f}k steps/s, {pb['pop'] / pb[pbw]['bare_s']:.2f} evals/s "
         f"({pct(pb[pbw]['step_share'])} of it inside stepSimulation)", "", ""),
        (f"PyBullet gaitlab, `processes` executor, {pbw} workers", f"{pb[pbw]['gaitlab_s']:.2f} s",
         f"{steps_pb / pb[pbw]['gaitlab_s'] / 1e3:.1f}k steps/s, {pb['pop'] / pb[pbw]['gaitlab_s']:.2f} evals/s",
         f"**{pct(pb[pbw]['ratio'])}** / {pct(pb[pbw]['cpu_ratio'])}", f">= 85 %: {ok(pb[pbw]['ratio'] >= 0.85)}"),
        (f"PyBullet bare PD loop, {pb1} process", f"{pb[pb1]['bare_s']:.2f} s",
         f"{steps_pb / pb[pb1]['bare_s'] / 1e3:.1f}k steps/s, {pb['pop'] / pb[pb1]['bare_s']:.2f} evals/s", "", ""),
        (f"PyBullet gaitlab, {pb1} worker", f"{pb[pb1]['gaitlab_s']:.2f} s",
         f"{steps_pb / pb[pb1]['gaitlab_s'] / 1e3:.1f}k steps/s, {pb['pop'] / pb[pb1]['gaitlab_s']:.2f} evals/s",
         f"{pct(pb[pb1]['ratio'])} / {pct(pb[pb1]['cpu_ratio'])}", ""),
    ]
    if "scaling" in pb:
        rows.append((f"PyBullet scaling {pb1} -> {pbw} workers", "", f"gaitlab {pb['scaling']:.2f}x, bare loop "
                     f"{pb['bare_scaling']:.2f}x", "", ""))
    rows += [
        (f"PyBullet worker start-up ({pbw} workers: spawn, import, build)", f"{pb[pbw]['startup_s']:.2f} s",
         "once per run", "", ""),
        (f"Peak memory, MuJoCo evaluating process, pop {mem['mujoco']['pop']}", "",
         f"{mem['mujoco']['worker_mb']:.0f} MB ({mem['mujoco']['before_eval_mb']:.0f} MB before the batch)", "",
         f"< 300 MB: {ok(mem['mujoco']['worker_mb'] < 300)}"),
        (f"Peak memory, largest PyBullet worker, pop {mem['pybullet']['pop']}", "",
         f"{mem['pybullet']['worker_mb']:.0f} MB (the parent, holding the batch's Rollout: "
         f"{mem['pybullet']['parent_mb']:.0f} MB)", "", f"< 300 MB: {ok(mem['pybullet']['worker_mb'] < 300)}"),
        (f"GA run, MuJoCo: {ga['generations']} generations, pop {ga['pop']}, {ga['duration']:g} s episodes",
         f"{ga['wall_s']:.1f} s", f"{ga['evals_per_s']:.1f} evals/s = **{ga['study_ratio']:.0f}x** the study's "
         f"~1 eval/s", "", f"< 120 s: {ok(ga['wall_s'] < 120)}"),
    ]
    if dk is not None:
        rows += drake_rows(dk)
    lines = [
        "# Performance",
        "",
        "Measured by `python benchmarks/throughput.py` (issue 6). Each comparison is made in one run, on the "
        "same compiled model, timestep (2 ms, control every 10 ms, 50 solver iterations) and population "
        f"(pop {mj['pop']} of the `sincos` law, half tripod mutants and half random gaits, "
        f"{mj['duration']:g} s episodes), with the two sides interleaved; times are medians of "
        f"{mj['repeats']} (MuJoCo) and {pb['repeats']} (PyBullet) repeats and ratios the medians of the "
        "per-repeat ratios.",
        "",
        "## Machine",
        "",
        f"* {info['nproc']} cores: {info['cpu']}; {info['memory']} RAM; {info['platform']}",
        "* " + ", ".join(f"{k} {v}" for k, v in info.items() if k not in ("nproc", "cpu", "memory", "platform")),
        f"* Load average (1 min) {load_start:.2f} at the start and {load_end:.2f} at the end: the cores are "
        "shared with other developers' test runs, so absolute numbers are noisy; the ratios of adjacent "
        "measurements much less so.",
        "",
        "## Results",
        "",
        "| measurement | time | throughput | of the limit: wall / CPU time | target |",
        "|---|---|---|---|---|",
        *[f"| {a} | {b} | {c} | {d} | {e} |" for a, b, c, d, e in rows],
        "",
        "*Of the limit*: the limit's time over gaitlab's for the same work, as wall time (the target's "
        "measure) and as CPU time (user + system of every process involved, from /proc: what the work "
        "costs, less disturbed by other processes' load). Scaling needs a free second core: read gaitlab's "
        "next to the engine limit's own, measured in the same repeats (with other test runs keeping the "
        "load near 3, both fall to about 1.1x).",
        "",
        "## What is measured",
        "",
        "* **MuJoCo engine limit**: one `mujoco.rollout` call on its own thread pool (every core) of the "
        "precomputed controls (targets held for 5 physics steps), output arrays preallocated, returning "
        "the state and sensor data of every step as `mujoco.rollout` does by default. Nothing else.",
        "* **MuJoCo gaitlab**: `Evaluator(params)` as a run calls it: the `sincos` targets of the population "
        "in numpy, the zero-order hold, `mujoco.rollout` calls of `chunk` (2) episodes queued on `threads` "
        "Python threads (mujoco.rollout releases the GIL), the Rollout built from the MJCF sensors (base "
        "pose, joints, torques, feet, contacts), divergence checks, the fitness, failure reasons and the "
        "generation's metrics record.",
        "* **PyBullet bare loop** (the limit): PyBullet must run our explicit PD servo law with "
        "TORQUE_CONTROL (docs/robot.md): PyBullet's own POSITION_CONTROL is a different servo, so a loop "
        "around it would simulate a different robot. The fair limit is therefore the least Python that this "
        "law needs: per physics step `getJointStates`, `clip(kp (q* - q) - kv dq)` in plain floats, "
        "`setJointMotorControlArray(TORQUE_CONTROL)`, `stepSimulation`, on precomputed targets; no "
        "recording, no Rollout, no fitness; in the same number of spawned processes as gaitlab, on the "
        "same contiguous chunks. The share of its time inside `stepSimulation` is the engine alone.",
        "* **PyBullet gaitlab**: the `processes` executor (workers built once, reused): the population cut "
        "into contiguous chunks, each worker computing targets, playing them with the backend's episode "
        "loop (the same servo law, plus base pose, foot states and contacts recorded every control step), "
        "fitness and failures, and sending the Rollout back, joined in order.",
        "* **Peak memory**: the peak resident set (VmHWM in /proc) of a fresh process evaluating the "
        "population once (MuJoCo: the process itself, which holds the batch's Rollout; PyBullet: the "
        "largest worker). Not `ru_maxrss`, which Linux carries from parent to child through fork and exec.",
        "* **Drake bare loop** (the limit): the same compiled plant (gaitlab's Drake model: the URDF, the PD "
        "actuators, the floor) in the same number of spawned processes, on the same chunks: per episode the "
        "initial state, then per control step the desired angles into the actuators' desired-state port and "
        "`Simulator.AdvanceTo`; nothing recorded. **Drake gaitlab**: the `processes` executor as for PyBullet "
        "(targets, the episode loop recording base pose, joints, torques, feet and contacts every control "
        "step, fitness, failures). Measured where pydrake is installed.",
        "* **GA run**: `start_run` of the default GA (pop 8, truncation, uniform crossover, 5 % mutation, "
        "t_max jitter on odd generations) on MuJoCo with the default executor, run folder written every "
        "generation, wall time from start to end including model building.",
        "",
        "## How gaitlab gets there",
        "",
        "* MuJoCo: episodes never step in Python. A batch is queued as small `mujoco.rollout` calls (2 "
        "episodes) on a thread pool, so every core stays busy until the batch ends (one call of 16 episodes "
        "on mujoco.rollout's own pool waits for its slowest episode: that measured ~85 % of the limit) and "
        "memory stays bounded (~6 MB per episode in flight; chunk Rollouts are copied into the batch's "
        "arrays as they arrive instead of concatenated at the end).",
        "* PyBullet: the per-step loop reads the joint states once per physics step (they serve the next "
        "step's servos and the record) and computes the servo law in plain floats (for 18 joints numpy's "
        "per-call overhead costs more than the arithmetic). The record is kept as flat lists of floats and "
        "turned into arrays after the episode: keeping PyBullet's per-step tuples alive had the garbage "
        "collector rescanning them (~7 % of the episode). Same IEEE operations and values, so Rollouts "
        "are bit-identical to the former numpy loop (checked field by field).",
        "* Drake: per control step one `AdvanceTo` over the physics steps; the servos' desired state is written "
        "into the input value fixed at the episode's start (no new `FixValue`), the state is read straight into "
        "the record's rows (one `GetPositionsAndVelocities`, the feet's cached poses and velocities, the "
        "sampled contact results without a copy), the ports are looked up once per model. What remains above "
        "the bare loop is reading what the Rollout records, above all the feet's kinematics and contacts. Rollouts are "
        "bit-identical to the golden record (tests/golden/drake_rollouts.json).",
        "* Workers build their backend and model once (`EpisodeSpec` in the pool initializer, or cached per "
        "recipe on a Dask worker) and are reused for every generation.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small populations and short episodes")
    ap.add_argument("--repeats", type=int, default=5, help="repeats of the MuJoCo measurements")
    ap.add_argument("--pb-repeats", type=int, default=3, help="repeats of the PyBullet measurements")
    ap.add_argument("--pop", type=int, default=64)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--ga-generations", type=int, default=100)
    ap.add_argument("--out", default=str(ROOT / "docs" / "performance.md"), help="'-': stdout only")
    ap.add_argument("--json", default=None, help="also write the raw numbers here")
    ap.add_argument("--dk-repeats", type=int, default=3, help="repeats of the Drake measurements")
    ap.add_argument("--skip", default="", help="comma list of sections to skip: mujoco,pybullet,drake,memory,ga")
    ap.add_argument("--from-json", default=None, help="only write the report from a --json file")
    ap.add_argument("--memory-child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.from_json:
        d = json.loads(Path(args.from_json).read_text())
        pb = {int(k) if k.isdigit() else k: v for k, v in d["pybullet"].items()}
        text = report(d["machine"], d["mujoco"], pb, d["memory"], d["ga"], *d["load"], dk=d.get("drake"))
        print(text) if args.out == "-" else Path(args.out).write_text(text)
        return 0
    if args.memory_child:
        print(json.dumps(_memory_child(args.memory_child, args.pop, args.duration)))
        return 0
    if args.quick:
        args.pop, args.duration, args.repeats, args.pb_repeats, args.ga_generations = 8, 1.0, 2, 1, 3
        args.dk_repeats = 1
    skip = set(args.skip.split(","))
    info = machine()
    load_start = load()
    print(f"machine: {info}\nload {load_start:.2f}", flush=True)
    mj = bench_mujoco(args.pop, args.duration, args.repeats) if "mujoco" not in skip else None
    print("mujoco", json.dumps(mj, default=float), flush=True)
    pb = (bench_pybullet(args.pop, args.duration, args.pb_repeats, (1, cores())) if "pybullet" not in skip
          else None)
    print("pybullet", json.dumps(pb, default=float), flush=True)
    dk = bench_drake(args.pop, args.duration, args.dk_repeats, cores()) if "drake" not in skip else None
    print(drake_line(dk) if "drake" not in skip else "drake: skipped (--skip)", flush=True)
    mem = {}
    if "memory" not in skip:
        for engine in ("mujoco", "pybullet"):
            mem[engine] = {**bench_memory(engine, args.pop, args.duration), "pop": args.pop}
    print("memory", json.dumps(mem), flush=True)
    ga = bench_ga(args.ga_generations, 8, args.duration) if "ga" not in skip else None
    print("ga", json.dumps(ga), flush=True)
    load_end = load()
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": info, "mujoco": mj, "pybullet": pb, "drake": dk,
                                               "memory": mem, "ga": ga, "load": [load_start, load_end]}, indent=1,
                                              default=float))
    if mj is None or pb is None or not mem or ga is None:
        return 0
    text = report(info, mj, pb, mem, ga, load_start, load_end, dk=dk)
    if args.out == "-":
        print(text)
    else:
        Path(args.out).write_text(text)
        print(text)
        print(f"written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
