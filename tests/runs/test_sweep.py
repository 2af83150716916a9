"""Sweeps: sampling, determinism across threads, chunks and workers, resume, agreement
with one live rig stepped the slow obvious way."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import numpy as np
import pytest

from finrocket_sim.core.errors import UserError
from finrocket_sim.runs.runner import run_scenario
from finrocket_sim.runs.scenario import load_scenario
from finrocket_sim.runs.sweep import chunk_ranges, execute, load_sweep, run_chunk, sample
from tests.cli.messages import one_message

SCENARIO = """\
name: short_pitch
preset: paper
config: rig
duration: {value: 1, unit: s}
sample_rate: {value: 100, unit: Hz}
inputs:
  - channel: pitch
    signal: step
    amplitude: {value: 8, unit: deg}
"""


def _files(tmp_path: Path, vary: str, *, runs: int = 6, chunk: int = 3, extra: str = "") -> Path:
    (tmp_path / "short.yaml").write_text(SCENARIO)
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(textwrap.dedent(f"""\
        name: test_sweep
        scenario: short.yaml
        runs: {runs}
        seed: 7
        chunk: {chunk}
        vary:
        """) + textwrap.indent(textwrap.dedent(vary), "  ") + extra)
    return sweep


VARY = """\
servo.kp: {distribution: uniform, low: -20, high: 20, unit: "%"}
scale.fin_lift: {distribution: normal, mean: 1.0, std: 0.05}
fin.bias: {distribution: normal, mean: 0, std: 0.5, unit: deg}
"""


def test_same_seed_same_table_whatever_the_threads_and_chunks(tmp_path):
    tables = []
    for nthread, chunk in ((1, 3), (2, 3), (2, 4)):
        sw = load_sweep(_files(tmp_path, VARY, chunk=chunk))
        out = tmp_path / f"out_{nthread}_{chunk}"
        execute(sw, load_scenario(sw.scenario_path), out, nthread=nthread)
        tables.append((out / "results.csv").read_bytes())
    assert tables[0] == tables[1] == tables[2]
    rows = tables[0].decode().splitlines()
    assert len(rows) == 7 and rows[0].startswith("run,servo_kp [N m/rad],scale_fin_lift [-]")


def test_a_run_equals_the_one_rig_simulation_of_its_parameters(tmp_path):
    """Run i of a sweep is the scenario run on the preset with run i's values: the same
    attitude, bit for bit (the batch engine and the runner step the same physics)."""
    import dataclasses

    vary = "servo.kp: {distribution: list, values: [0.5], unit: N m/rad}\n"
    sw = load_sweep(_files(tmp_path, vary))
    scen = load_scenario(sw.scenario_path)
    res = run_chunk(sw, scen, np.array([0]), nthread=1)
    p = dataclasses.replace(scen.params, servo=dataclasses.replace(scen.params.servo, kp=0.5))
    ref = run_scenario(dataclasses.replace(scen, params=p), "nonlinear")
    from finrocket_sim.compare.stepinfo import step_info

    info = step_info(ref.t, ref["theta_deg"])
    assert res["metrics"][0, 0] == info.peak  # pitch_peak_deg
    assert res["metrics"][0, 5] == info.settling_time_s or (
        np.isnan(res["metrics"][0, 5]) and not np.isfinite(info.settling_time_s))


def test_distributions_are_what_they_say(tmp_path):
    sw = load_sweep(_files(tmp_path, """\
        air.density: {distribution: truncated_normal, mean: 1.2, std: 0.1, low: 1.15,
                      high: 1.3, unit: kg/m^3}
        servo.rate_limit: {distribution: grid, low: 400, high: 800, n: 3, unit: deg/s}
        gimbal.pitch.damping: {distribution: lognormal, median: 0.0001, sigma: 0.5, unit: N m s/rad}
        """, runs=3000))
    x = sample(sw, load_scenario(sw.scenario_path).params)
    assert x[:, 0].min() >= 1.15 and x[:, 0].max() <= 1.3
    # and inside them the normal's shape: scipy's truncnorm mean, within four standard
    # errors of 3000 draws (its std / sqrt(3000) = 0.08 % of the mean)
    from scipy.stats import truncnorm

    tn = truncnorm((1.15 - 1.2) / 0.1, (1.3 - 1.2) / 0.1, loc=1.2, scale=0.1)
    assert abs(x[:, 0].mean() - tn.mean()) < 4 * tn.std() / np.sqrt(x.shape[0])
    # the grid's points in order, in SI (rad/s)
    np.testing.assert_allclose(x[:3, 1], np.radians([400, 600, 800]), rtol=1e-15)
    # median of 3000 lognormal draws: standard error ~ 1.25 sigma/sqrt(n) = 1.1 % in log
    assert abs(np.log(np.median(x[:, 2]) / 1e-4)) < 0.05


def test_resume_redoes_no_finished_chunk(tmp_path):
    sw = load_sweep(_files(tmp_path, VARY, runs=9, chunk=3))
    scen = load_scenario(sw.scenario_path)
    out = tmp_path / "out"

    def stop_after_two(done, total, elapsed):
        if done >= 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        execute(sw, scen, out, progress=stop_after_two)
    assert len(list((out / "chunks").glob("chunk_*.npz"))) == 2
    with pytest.raises(UserError, match="--resume"):
        execute(sw, scen, out)
    summary = execute(sw, scen, out, resume=True)
    assert summary["chunks_run"] == 1 and summary["chunks_resumed"] == 2
    whole = tmp_path / "whole"
    execute(sw, scen, whole)
    assert (out / "results.csv").read_bytes() == (whole / "results.csv").read_bytes()
    assert len(chunk_ranges(sw)) == 3


@pytest.mark.parametrize("vary, match", [
    ("fins.nonsense: {distribution: normal, mean: 1, std: 1}\n", "not a preset quantity"),
    ("servo.kp: {distribution: gauss, mean: 1, std: 1}\n", "distribution"),
    ("servo.kp: {distribution: normal, mean: 1, std: 1, unit: deg}\n", "allowed"),
    ("servo.kp: {distribution: uniform, low: 2, high: 1}\n", "low <= high"),
])
def test_bad_sweep_files_name_the_key(tmp_path, vary, match):
    with pytest.raises(UserError, match=match):
        load_sweep(_files(tmp_path, vary))


def test_an_unphysical_draw_is_refused_with_its_run(tmp_path):
    sw = load_sweep(_files(tmp_path, "gimbal.pitch.coulomb: {distribution: list, values: [1.0], "
                                     "unit: N m}\n"))
    with pytest.raises(UserError, match="run 0"):
        run_chunk(sw, load_scenario(sw.scenario_path), np.array([0]))


# ---------------------------------------------------------------------------------------
# closed loop
# ---------------------------------------------------------------------------------------
def _pid_file(tmp_path: Path, rate_hz: float) -> Path:
    text = (Path(__file__).resolve().parents[2] / "controllers" / "pid.yaml").read_text()
    path = tmp_path / f"pid_{rate_hz:g}.yaml"
    path.write_text(text.replace("rate: {value: 100, unit: Hz}",
                                 f"rate: {{value: {rate_hz:g}, unit: Hz}}"))
    return path


def _closed_files(tmp_path: Path, *, rate_hz: float = 50, runs: int = 4, chunk: int = 2,
                  amplitude_deg: float = 10,
                  delay: str = "distribution: uniform, low: 20, high: 35",
                  targets: str = "", controller: Path | None = None,
                  duration_s: float = 1.2) -> Path:
    ctl = controller or _pid_file(tmp_path, rate_hz)
    sweep = tmp_path / "closed.yaml"
    sweep.write_text(textwrap.dedent(f"""\
        name: closed_sweep
        scenario:
          name: hold
          preset: paper
          config: rig
          duration: {{value: {duration_s}, unit: s}}
          sample_rate: {{value: 100, unit: Hz}}
          controller: {ctl}
          references:
            - {{track: pitch, signal: step, amplitude: {{value: {amplitude_deg}, unit: deg}},
               start: {{value: 0.1, unit: s}}}}
        runs: {runs}
        seed: 3
        chunk: {chunk}
        keep: {{what: trajectories, downsample: 1}}
        vary:
          servo.rate_limit: {{distribution: uniform, low: 300, high: 800, unit: deg/s}}
          servo.kp: {{distribution: uniform, low: -30, high: 30, unit: "%"}}
          scale.fin_lift: {{distribution: normal, mean: 1.0, std: 0.1}}
          fin.bias: {{distribution: normal, mean: 0, std: 0.5, unit: deg}}
          controller.delay: {{{delay}, unit: ms}}
        """) + targets)
    return sweep


def _reference_closed_loop(sw, scen, run: int):
    """Run `run` of a closed-loop sweep the slow obvious way: one live rig (its own MjData,
    stepped by mujoco.rollout, not the sweep's batch engine) stepped one physics step at a
    time, the servo command at step s being the controller output of sample
    floor((s - e) / P) (e: the run's delay beyond the controller's own, P: physics steps
    per controller sample), read by `RigBatch.outputs` at each sample (its sensor values
    are held to MuJoCo's own in tests/nonlinear/test_sensors.py)."""
    import mujoco

    from finrocket_sim.nonlinear.batch import RigBatch
    from finrocket_sim.runs.sweep import run_seed, run_spec

    spec = run_spec(sw, scen.params, sample(sw, scen.params)[run])
    loop = sw.closed_loop
    ctl = scen.new_controller()
    ctl.reset(batch=2)
    dt = scen.timestep
    per, m = scen.steps_per_sample, loop.samples_per_update
    e = int(round((spec.delay - loop.design_delay) / dt))
    sim = RigBatch(spec.params, scen.config, live=True, seeds=[run_seed(sw, run)])
    sim.set_scales(**spec.scales)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, sim.model.body("tunnel").quat)
    air = np.array([-spec.params.air.speed, 0.0, 0.0]) @ rot.reshape(3, 3).T
    t = scen.times()
    outputs, theta, at_limit = [np.zeros(4)], [], 0
    lim = min(ctl.fin_limit, spec.params.servo.deflection_range)
    for k in range(t.size):
        sim.set_wind(air)
        o = sim.outputs()
        theta.append(o.euler[0, 1])
        if k % m == 0:
            r = loop.amplitude if t[k] >= loop.start else 0.0
            meas = np.concatenate([o.imu_euler[0], o.imu_gyro[0], o.fin_angles[0]])
            fins = ctl.update(np.vstack([meas, meas]), {"theta": r})[0]
            outputs.append(fins)
            at_limit += bool(np.any(np.abs(fins) >= lim * (1 - 1e-12)))
        if k < t.size - 1:
            for s in range(k * per, (k + 1) * per):
                sim.command(outputs[max((s - e) // (m * per) + 1, 0)] + spec.bias)
                sim.advance(1)
    return np.degrees(theta), e, at_limit * loop.period


def test_a_closed_loop_run_is_the_one_rig_loop_with_its_delay(tmp_path):
    """Run i of a closed-loop sweep (controller at half the sample rate, delays that fall
    between samples or reach past a whole controller period, servo rate limit and gain
    varied) is the slow one-rig loop, bit for bit in a chunk of its own and in a chunk with
    others."""
    # delays of 0, 13, 7 and 45 physics steps beyond the controller's own (one controller
    # period: 20 steps; the last reaches back past the first sample for 45 steps)
    sw = load_sweep(_closed_files(tmp_path, amplitude_deg=28,
                                  delay="distribution: list, values: [20, 33, 27, 65]"))
    scen = sw.scenario()
    assert sw.closed_loop.samples_per_update == 2
    runs = [0, 1, 2, 3]
    together = run_chunk(sw, scen, np.array(runs), nthread=2)
    extras = []
    for run in runs:
        ref, e, sat = _reference_closed_loop(sw, scen, run)
        extras.append(e)
        alone = run_chunk(sw, scen, np.array([run]), nthread=1)
        np.testing.assert_array_equal(alone["trajectories"][0, :, 1], ref)
        np.testing.assert_array_equal(together["trajectories"][runs.index(run), :, 1], ref)
        assert alone["metrics"][0, -1] == sat  # saturation time
    assert extras == [0, 13, 7, 45]
    assert together["metrics"][:, -1].max() > 0  # a 28 deg step saturates the fins


def sweep_runs_against_run(tmp_path: Path, *, runs: int, chunks=(1, 3, 64),
                           workers=(1, 2)) -> dict:
    """Execute a closed-loop sweep (delays between samples, servo and lift varied, fin bias)
    at each chunk size and worker count, and fly every run's dispersed scenario through
    `run` (the product's single-run path). Returns {"tables": results.csv bytes per
    setting, "mismatches": (setting, run) whose kept trajectory differs from run's by a
    single bit, "trajectories": the first setting's}."""
    from finrocket_sim.runs.runner import NonlinearBackend
    from finrocket_sim.runs.sweep import RECORDED, dispersed_scenario

    tmp_path.mkdir(parents=True, exist_ok=True)
    tables, kept = {}, {}
    for chunk in chunks:
        for nthread in workers:
            sw = load_sweep(_closed_files(tmp_path, runs=runs, chunk=chunk, duration_s=0.4))
            out = tmp_path / f"out_{chunk}_{nthread}"
            execute(sw, sw.scenario(), out, nthread=nthread)
            tables[(chunk, nthread)] = (out / "results.csv").read_bytes()
            kept[(chunk, nthread)] = np.load(out / "trajectories.npy")
    scen = sw.scenario()
    mismatches = []
    for i in range(runs):
        traj = NonlinearBackend().run(dispersed_scenario(sw, scen, i))
        alone = np.column_stack([traj[c] for c in RECORDED])
        for setting, k in kept.items():
            if k[i].tobytes() != alone.tobytes():
                mismatches.append((setting, i))
    return {"tables": tables, "mismatches": mismatches,
            "trajectories": kept[(chunks[0], workers[0])]}


def test_a_sweep_run_is_run_of_its_dispersed_scenario(tmp_path):
    """Run i of a closed-loop sweep is `run` of run i's scenario, bit for bit, whatever the
    chunk size and worker count."""
    got = sweep_runs_against_run(tmp_path, runs=8, chunks=(1, 3, 8))
    assert got["mismatches"] == []
    assert len(set(got["tables"].values())) == 1
    assert np.isfinite(got["trajectories"]).all()


@pytest.mark.slow
def test_a_sweep_run_is_run_of_its_dispersed_scenario_at_any_blas_threads(tmp_path):
    """The same at chunk sizes 1, 3 and 64 of 64 runs, with 1 and 2 workers, here and in a
    process whose BLAS runs on one thread (OPENBLAS_NUM_THREADS=1 must be set before numpy
    loads): the same trajectories and tables in both."""
    import subprocess
    import sys

    here = sweep_runs_against_run(tmp_path / "here", runs=64)
    assert here["mismatches"] == []
    assert len(set(here["tables"].values())) == 1
    script = ("import pickle, sys; from pathlib import Path; "
              "from tests.runs.test_sweep import sweep_runs_against_run; "
              "got = sweep_runs_against_run(Path(sys.argv[1]), runs=64); "
              "pickle.dump(got, open(sys.argv[2], 'wb'))")
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    root = Path(__file__).resolve().parents[2]
    subprocess.run([sys.executable, "-c", script, str(tmp_path / "one"),
                    str(tmp_path / "one.pkl")], check=True, env=env, cwd=root)
    import pickle

    one = pickle.loads((tmp_path / "one.pkl").read_bytes())
    assert one["mismatches"] == []
    assert set(one["tables"].values()) == set(here["tables"].values())
    assert one["trajectories"].tobytes() == here["trajectories"].tobytes()


def test_closed_loop_figures_against_their_definitions(tmp_path):
    from finrocket_sim.compare.stepinfo import step_info

    lqr = Path(__file__).resolve().parents[2] / "controllers" / "lqr.yaml"
    sw = load_sweep(_closed_files(tmp_path, runs=1, controller=lqr, duration_s=2.5,
                                  delay="distribution: list, values: [10]"))
    scen = sw.scenario()
    res = run_chunk(sw, scen, np.array([0]), nthread=1)
    t, y = scen.times(), res["trajectories"][0, :, 1]
    cols = sw.closed_loop.columns()
    got = dict(zip(cols, res["metrics"][0], strict=True))
    on = t >= 0.1
    r = np.where(on, 10.0, 0.0)
    tail = t >= t[-1] - 0.1 * t[-1]  # the steady state: the last 10 % of the record
    np.testing.assert_allclose(got["pitch_final_error_deg"], 10.0 - y[tail].mean(),
                               rtol=0, atol=1e-6)  # window edges: within a sample's weight
    assert got["pitch_rms_error_deg"] == pytest.approx(np.sqrt(np.mean((r - y) ** 2)),
                                                       rel=1e-12)  # the same sum
    info = step_info(t[on] - 0.1, y[on], y_final=10.0)
    assert y.max() > 10  # the LQR overshoots a little: the figure is not the clip at 0
    assert got["pitch_overshoot_pct"] == pytest.approx(100 * (y.max() - 10) / 10, abs=1e-12)
    assert np.isfinite(info.settling_time_s)  # settled within the run
    assert got["pitch_settling_time_s"] == info.settling_time_s
    assert got["pitch_peak_deg"] == y[np.argmax(np.abs(y))]


def test_closed_loop_same_table_whatever_the_threads_and_chunks(tmp_path):
    tables = []
    for nthread, chunk in ((1, 2), (2, 2), (2, 3)):
        sw = load_sweep(_closed_files(tmp_path, chunk=chunk, runs=5))
        out = tmp_path / f"out_{nthread}_{chunk}"
        execute(sw, sw.scenario(), out, nthread=nthread)
        tables.append((out / "results.csv").read_bytes())
    assert tables[0] == tables[1] == tables[2]


def test_targets_fraction_is_counted_from_the_table(tmp_path):
    targets = textwrap.dedent("""\
        targets:
          settling_time: {value: 0.6, unit: s}
          overshoot: {value: 15, unit: "%"}
          steady_state_error: {value: 0.2, unit: deg}
        """)
    sw = load_sweep(_closed_files(tmp_path, runs=6, chunk=3, targets=targets))
    out = tmp_path / "out"
    summary = execute(sw, sw.scenario(), out, nthread=2)
    lines = (out / "results.csv").read_text().splitlines()
    head = lines[0].split(",")
    rows = [dict(zip(head, line.split(","), strict=True)) for line in lines[1:]]

    def meets(row):
        f = {k: float(v) if v else np.nan for k, v in row.items()}
        return (f["pitch_settling_time_s"] <= 0.6 and f["pitch_overshoot_pct"] <= 15
                and abs(f["pitch_final_error_deg"]) <= 0.2 and f["diverged"] == 0)

    expect = sum(meets(r) for r in rows)
    assert summary["targets"]["met"] == expect
    assert summary["targets"]["fraction_met"] == expect / 6
    assert summary["targets"]["targets"]["pitch_settling_time_s"]["limit"] == 0.6


@pytest.mark.parametrize("kw, match", [
    ({"rate_hz": 40}, "not a whole multiple of the scenario's sample period"),
    ({"duration_s": 0.1}, "starts at 0.1 s, not before its end"),
    ({"delay": "distribution: uniform, low: 5, high: 30"}, "below the controller's own 20 ms"),
])
def test_bad_closed_loop_sweeps_say_the_fix(tmp_path, kw, match):
    with pytest.raises(UserError, match=match):
        sw = load_sweep(_closed_files(tmp_path, runs=8, **kw))
        run_chunk(sw, sw.scenario(), np.arange(8))


# ---------------------------------------------------------------------------------------
# Dask: the same table through a cluster, and after losing a worker
# ---------------------------------------------------------------------------------------
REPO = Path(__file__).resolve().parents[2]


def _dask_bin() -> Path:
    import sys

    return Path(sys.executable).parent / "dask"


def _start(args: list[str], log: Path):
    """A Dask process in its own session (so that the whole of it can be stopped)."""
    import os
    import subprocess

    env = {**os.environ, "PYTHONPATH": str(REPO)}
    with open(log, "w") as fh:
        return subprocess.Popen([str(_dask_bin()), *args], stdout=fh, stderr=subprocess.STDOUT,
                                env=env, start_new_session=True)


def _stop(proc) -> None:
    import os
    import signal
    import subprocess

    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        pass


@pytest.mark.slow
def test_a_cluster_that_loses_a_worker_gives_the_same_table(tmp_path):
    """Scheduler and two workers on the loopback; one worker is killed once the first chunk
    has arrived; its chunk is run again on the other and the table is the local one."""
    import json
    import threading
    import time

    pytest.importorskip("distributed")
    from distributed import Client

    if not _dask_bin().is_file():
        pytest.skip("no dask command next to this Python")
    sw = load_sweep(_closed_files(tmp_path, runs=8, chunk=2))
    scen = sw.scenario()
    execute(sw, scen, tmp_path / "local", nthread=2)
    sched_file = tmp_path / "scheduler.json"
    procs = {"scheduler": _start(["scheduler", "--host", "127.0.0.1", "--port", "0",
                                  "--no-dashboard", "--scheduler-file", str(sched_file)],
                                 tmp_path / "scheduler.log")}
    client = None
    try:
        deadline = time.monotonic() + 60
        while not sched_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert sched_file.is_file(), (tmp_path / "scheduler.log").read_text()
        for name in ("wa", "wb"):
            procs[name] = _start(["worker", "--scheduler-file", str(sched_file), "--nthreads",
                                  "1", "--no-nanny", "--no-dashboard", "--name", name,
                                  "--death-timeout", "60"], tmp_path / f"{name}.log")
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        client = Client(address, timeout=30)
        client.wait_for_workers(2, timeout=90)
        killed = {}

        def kill_one(done, total, elapsed):
            if not killed and done > 0:  # after the first chunk (0: the start's report)
                names = {w: i.get("name") for w, i in client.scheduler_info()["workers"].items()}
                busy = client.processing()
                killed["busy"] = [len(v) for w, v in busy.items() if names.get(w) == "wb"]
                _stop(procs["wb"])
                killed["at"] = done

        result = {}

        def run():
            try:
                result["summary"] = execute(sw, scen, tmp_path / "cluster", scheduler=address,
                                            progress=kill_one)
            except BaseException as exc:  # reported below, in the test's thread
                result["error"] = exc

        th = threading.Thread(target=run, daemon=True)
        th.start()
        th.join(timeout=240)
        assert not th.is_alive(), "the sweep did not finish within 240 s"
        assert "error" not in result, result.get("error")
        # it had work assigned (running or queued on it): the kill loses at least one chunk
        assert killed["at"] == 2 and len(killed["busy"]) == 1 and killed["busy"][0] >= 1
        assert procs["wb"].poll() is not None
        assert ((tmp_path / "cluster" / "results.csv").read_bytes()
                == (tmp_path / "local" / "results.csv").read_bytes())
    finally:
        if client is not None:
            client.close()
        for proc in procs.values():
            _stop(proc)


@pytest.mark.slow
def test_an_embedded_local_cluster_gives_the_same_table(tmp_path):
    pytest.importorskip("distributed")
    sw = load_sweep(_closed_files(tmp_path, runs=4, chunk=2))
    scen = sw.scenario()
    execute(sw, scen, tmp_path / "local", nthread=1)
    summary = execute(sw, scen, tmp_path / "cluster", workers=2)
    assert summary["where"].startswith("Dask LocalCluster (2 workers)")
    assert ((tmp_path / "cluster" / "results.csv").read_bytes()
            == (tmp_path / "local" / "results.csv").read_bytes())


def test_an_open_loop_run_under_changing_wind_is_the_one_rig_run(tmp_path):
    """Stretches of steady wind go to the engine in one call each, a gust sample by sample:
    still the runner's trajectory bit for bit (inline scenario; nominal rig)."""
    sweep = tmp_path / "windy.yaml"
    sweep.write_text(textwrap.dedent("""\
        name: windy
        scenario:
          name: windy_pitch
          preset: paper
          config: rig
          duration: {value: 1.2, unit: s}
          sample_rate: {value: 100, unit: Hz}
          inputs:
            - {channel: pitch, signal: step, amplitude: {value: 6, unit: deg}}
            - {fin: 2, signal: step, amplitude: {value: 1, unit: deg},
               start: {value: 0.3, unit: s}, stop: {value: 0.5, unit: s}}
          wind:
            speed: {value: 13.2, unit: m/s}
            steps:
              - {time: {value: 0.4, unit: s}, change: {value: [1.5, 0, 0], unit: m/s}}
            gusts:
              - {start: {value: 0.6, unit: s}, duration: {value: 0.2, unit: s},
                 peak: {value: [0, 1.0, 0], unit: m/s}}
        runs: 2
        seed: 1
        vary:
          servo.kp: {distribution: list, values: [0.6], unit: N m/rad}
        keep: {what: trajectories, downsample: 1}
        """))
    sw = load_sweep(sweep)
    assert sw.scenario_path is None and sw.scenario_inline["name"] == "windy_pitch"
    scen = sw.scenario()
    res = run_chunk(sw, scen, np.array([0, 1]), nthread=2)
    ref = run_scenario(scen, "nonlinear")
    from finrocket_sim.runs.sweep import RECORDED

    for k, name in enumerate(RECORDED):
        np.testing.assert_array_equal(res["trajectories"][0, :, k], ref[name])


def test_the_command_runs_a_closed_loop_sweep_and_draws_it(tmp_path, capsys):
    import json

    from finrocket_sim.cli import main

    sweep = _closed_files(tmp_path, runs=3, chunk=2, targets=textwrap.dedent("""\
        targets:
          overshoot: {value: 15, unit: "%"}
        """))
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--threads", "1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["closed_loop"]["reference"] == "theta"
    assert summary["closed_loop"]["controller_period_s"] == pytest.approx(0.02, rel=1e-12)
    lines = (out / "results.csv").read_text().splitlines()
    rows = [dict(zip(lines[0].split(","), ln.split(","), strict=True)) for ln in lines[1:]]
    met = sum(float(r["pitch_overshoot_pct"] or "nan") <= 15 and r["diverged"] == "0"
              for r in rows)
    assert summary["targets"]["fraction_met"] == met / 3  # counted from the printed table
    for png in ("hist.png", "scatter.png", "envelope.png"):
        assert (out / png).stat().st_size > 10_000
    # the sweep writes its page itself (no `report` needed), naming its targets' count
    page = (out / "report.html").read_text(encoding="utf-8")
    assert f"{met} of 3" in page


@pytest.mark.parametrize("extra, match", [
    ("controller.delay: {distribution: list, values: [10], unit: ms}\n", "needs a 'controller'"),
    ("simulation.timestep: {distribution: list, values: [0.001]}\n", "time step"),
])
def test_closed_loop_keys_need_a_closed_loop(tmp_path, extra, match):
    with pytest.raises(UserError, match=match):
        load_sweep(_files(tmp_path, VARY + extra))


@pytest.mark.parametrize("extra", ["reference: {axis: pitch}\n",
                                   "controller: ../controllers/lqr.yaml\n"])
def test_a_sweeps_own_controller_or_reference_is_refused(tmp_path, extra):
    """They are the base scenario's: the message says where they belong."""
    path = _files(tmp_path, VARY, extra=extra)
    with pytest.raises(UserError, match="belongs in the base scenario"):
        load_sweep(path)


def test_targets_need_a_closed_loop_scenario(tmp_path):
    path = _files(tmp_path, VARY, extra="targets: {overshoot: {value: 15, unit: '%'}}\n")
    with pytest.raises(UserError, match="'targets' needs a closed-loop base scenario"):
        load_sweep(path)


def _finished_chunks(out: Path) -> int:
    return sum(not p.name.endswith(".tmp.npz") for p in (out / "chunks").glob("chunk_*.npz"))


def _workers_of(pid: int) -> set[int]:
    """The child processes of pid now (Linux /proc)."""
    out = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out |= {int(c) for c in (task / "children").read_text().split()}
        except OSError:  # the thread ended meanwhile
            pass
    return out


_PROC_CHILDREN = Path(f"/proc/self/task/{os.getpid()}/children").is_file()


def _start_sweep(tmp_path: Path, duration_s: float = 15):
    """`finrocket-sim sweep` of 10 one-run chunks in a child process, once two chunks are
    written: (process, sweep file, out folder, its worker processes seen)."""
    import subprocess
    import sys
    import time

    sweep = _files(tmp_path, VARY, runs=10, chunk=1)
    # long runs: a chunk lasts long enough to be caught running
    (tmp_path / "short.yaml").write_text(SCENARIO.replace(
        "{value: 1, unit: s}", f"{{value: {duration_s:g}, unit: s}}"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "finrocket_sim", "sweep", str(sweep), "--out", str(out),
           "--threads", "2", "--no-plots"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    workers: set[int] = set()
    deadline = time.monotonic() + 120
    while _finished_chunks(out) < 2:
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        workers |= _workers_of(proc.pid)
        time.sleep(0.02)
    return proc, sweep, out, workers | _workers_of(proc.pid)


@pytest.mark.skipif(not _PROC_CHILDREN, reason="needs Linux /proc/<pid>/task/<tid>/children")
@pytest.mark.slow
def test_a_killed_worker_fails_the_sweep_with_its_chunk(tmp_path):
    """A worker process killed mid-chunk (the OOM killer, a crash) fails the sweep with one
    line naming the chunk (exit 1), instead of leaving it waiting for a result."""
    import signal
    import time

    proc, _, out, _ = _start_sweep(tmp_path, duration_s=60)  # chunks of about 1 s
    running = _workers_of(proc.pid)
    while not running:  # between two chunks
        time.sleep(0.005)
        running = _workers_of(proc.pid)
    os.kill(max(running), signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    lines = err.strip().splitlines()
    assert "ended (exit code -9) without its result" in lines[-1] and "--resume" in lines[-1]
    assert "Traceback" not in err


@pytest.mark.skipif(not _PROC_CHILDREN, reason="needs Linux /proc/<pid>/task/<tid>/children")
@pytest.mark.slow
def test_sigterm_ends_the_worker_processes_and_resume_finishes(tmp_path):
    """SIGTERM to a sweep running its chunks in worker processes: exit 143 with one line,
    no worker left behind, the finished chunks kept; --resume then runs only the others
    and gives the table of an uninterrupted sweep."""
    import json
    import signal

    from finrocket_sim.cli import main

    proc, sweep, out, workers = _start_sweep(tmp_path)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143
    assert "Traceback" not in err
    assert len(workers) >= 2  # the chunks ran in worker processes, one a chunk
    for pid in workers:  # ended and reaped, not orphaned
        assert not Path(f"/proc/{pid}").exists()
    done = _finished_chunks(out)
    assert 2 <= done < 10
    assert main(["sweep", str(sweep), "--out", str(out), "--resume", "--no-plots",
                 "--json"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["chunks_resumed"] == done and summary["chunks_run"] == 10 - done
    whole = tmp_path / "whole"
    assert main(["sweep", str(sweep), "--out", str(whole), "--threads", "1",
                 "--no-plots"]) == 0
    assert (out / "results.csv").read_bytes() == (whole / "results.csv").read_bytes()


def test_a_bad_draw_in_a_worker_process_is_the_commands_one_line(tmp_path):
    """A chunk that fails in a worker process fails the command with its one line (exit 2),
    as it does in this process. In a process of its own: here, threads that earlier tests
    left (Dask's) make the sweep run its chunks in threads."""
    import subprocess
    import sys

    sweep = _files(tmp_path, "gimbal.pitch.coulomb: {distribution: list, values: [0.001, 1.0], "
                             "unit: N m}\n", runs=4, chunk=1)
    done = subprocess.run([sys.executable, "-m", "finrocket_sim", "sweep", str(sweep), "--out",
                           str(tmp_path / "out"), "--threads", "2", "--no-plots"],
                          capture_output=True, text=True, timeout=120)
    line = one_message(done.stderr, done.returncode, 2)  # (its progress lines aside)
    assert "not physical" in line, line
    assert any(f"run {r} " in line for r in (1, 3))  # the odd runs draw 1 N m


def test_a_truncated_normal_keeps_enough_of_its_mass_to_be_one(tmp_path):
    # bounds 4 to 5 standard deviations above the mean keep 3.1e-5 of the normal: a real
    # (if lopsided) distribution, drawn inside its bounds; 5 to 6 keep 2.9e-7, below the
    # 1e-6 the file reader asks for: the draws would pile up at the lower bound
    near = ("scale.fin_lift: {distribution: truncated_normal, mean: 1, std: 0.01, "
            "low: 1.04, high: 1.05}\n")
    sw = load_sweep(_files(tmp_path, near, runs=200))
    x = sample(sw, load_scenario(sw.scenario_path).params)[:, 0]
    assert np.all((x >= 1.04) & (x <= 1.05))
    for low, high in (("1.05", "1.06"), ("0.94", "0.95")):  # either tail
        far = near.replace("low: 1.04, high: 1.05", f"low: {low}, high: {high}")
        with pytest.raises(UserError, match=r"keeps 2\.9e-07 of its normal"):
            load_sweep(_files(tmp_path, far))
