"""The Python package against the command line: the same numbers bit for bit, the same files byte for byte,
the same error messages; the documented shapes and units; the dynamics of Model; progress and the GIL."""

import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import gaitopt
from conftest import run_gait

#: The files `gait optimize` writes for one subject; summary.json differs in its timings only.
OUTPUTS = [
    "model.urdf",
    "trajectory.csv",
    "guess.csv",
    "joint_angles.mot",
    "problem.json",
    "solver.csv",
    "gains.bin",
    "summary.json",
]


def _without_timings(b: bytes) -> dict:
    s = json.loads(b)
    s.pop("timings")
    return s


def _csv(path: Path):
    header = path.read_text().splitlines()[0].split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


@pytest.fixture(scope="module")
def s01_pair(tmp_path_factory, repo, gait_bin):
    """s01 solved by `gait optimize` and by `gaitopt.optimize` (both converged, physical preset)."""
    d = tmp_path_factory.mktemp("s01")
    cli = run_gait(gait_bin, ["optimize", "--subject", repo / "models/subjects/s01.toml", "--out", d / "cli", "-q"], d)
    assert cli.returncode == 0, cli.stderr
    sol = gaitopt.optimize(gaitopt.Subject.load(repo / "models/subjects/s01.toml"), progress=False)
    sol.save(d / "py")
    return d, sol


def test_optimize_gives_the_command_lines_bytes(s01_pair):
    d, sol = s01_pair
    assert sol.status == "converged" and sol.converged
    assert sorted(p.name for p in (d / "py").iterdir()) == sorted(p.name for p in (d / "cli").iterdir())
    for f in (d / "cli").iterdir():
        a, b = f.read_bytes(), (d / "py" / f.name).read_bytes()
        if f.name == "summary.json":
            assert _without_timings(a) == _without_timings(b)
        elif f.name == "outputs.json":
            # The output set's manifest: the same but for summary.json's hash and size (its timings differ).
            ma, mb = json.loads(a), json.loads(b)
            ma["files"].pop("summary.json")
            mb["files"].pop("summary.json")
            assert ma == mb
        else:
            assert a == b, f"{f.name} differs between gait optimize and gaitopt.optimize"


def test_the_arrays_are_the_csvs_numbers_bit_for_bit(s01_pair):
    d, sol = s01_pair
    header, data = _csv(d / "cli" / "trajectory.csv")
    col = {h: i for i, h in enumerate(header)}
    n = data.shape[0]
    nu = len(sol.joint_names)
    assert nu == 36
    assert np.array_equal(sol.t, data[:, col["time"]])
    assert np.array_equal(sol.q[:, 7:], data[:, [col[j] for j in sol.joint_names]])
    assert np.array_equal(sol.tau, data[:, [col[f"tau_{j}"] for j in sol.joint_names]])
    assert np.array_equal(sol.com, data[:, [col["com_x"], col["com_y"], col["com_z"]]])
    for frame, f in sol.forces.items():
        comps = ["fx", "fy", "fz", "tx", "ty", "tz"][: f.shape[1]]
        assert np.array_equal(f, data[:, [col[f"f_{frame}_{c}"] for c in comps]]), frame
    summary = json.loads((d / "cli" / "summary.json").read_text())
    assert sol.iterations == summary["iterations"]
    assert sol.cost == summary["cost"]
    assert n == summary["nodes"] + 1


def test_shapes_and_units_are_as_documented(s01_pair):
    _, sol = s01_pair
    n = len(sol.t)
    assert sol.t.shape == (n,) and sol.phase.shape == (n,)
    assert sol.q.shape == (n, 43) and sol.v.shape == (n, 42) and sol.tau.shape == (n, 36)
    assert sol.com.shape == (n, 3)
    assert sol.t[0] == 0.0 and np.all(np.diff(sol.t) > 0)
    assert sol.t[-1] == pytest.approx(sol.summary["gait"]["stride_time"], rel=1e-9)
    assert sol.phase[0] == 1 and sol.phase[-1] == 8
    # Unit quaternions; a CoM about 0.9 m high (m, not mm); joint angles in rad.
    assert np.allclose(np.linalg.norm(sol.q[:, 3:7], axis=1), 1.0, atol=1e-9)
    assert 0.7 < sol.com[:, 2].min() < sol.com[:, 2].max() < 1.1
    knee = sol.q[:, 7 + sol.joint_names.index("knee_angle_r")]
    assert -np.pi / 2 < knee.min() < -0.5 and knee.max() < 0.1
    # Forces in N: the feet carry the body weight on average over the cycle.
    fz = sum(f[:, 2] for f in sol.forces.values())
    weight = sol.subject.mass * 9.81
    mean_fz = np.sum(fz[:-1] * np.diff(sol.t)) / sol.t[-1]
    assert mean_fz == pytest.approx(weight, rel=0.05)
    assert all(f.shape[0] == n and f.shape[1] in (3, 6) for f in sol.forces.values())
    with pytest.raises(ValueError):
        sol.q[0, 0] = 1.0  # read-only: the solution is what was written


def test_a_subject_of_figures_gives_the_command_lines_bytes(outside, gait_bin):
    cli = run_gait(gait_bin, ["optimize", "--height", "1.8", "--mass", "75", "--out", "cli", "-q", "--max-iter", "3"], outside)
    assert cli.returncode == 3, cli.stderr  # not converged in 3 iterations
    s = gaitopt.Subject(height=1.8, mass=75)
    assert (s.id, s.height, s.mass, s.sex) == ("h1.80_m75.0_male", 1.8, 75.0, "male")
    sol = gaitopt.optimize(s, max_iter=3, progress=False)
    assert sol.status == "max_iterations" and sol.iterations == 3
    sol.save("py")
    for f in OUTPUTS:
        a, b = (outside / "cli" / f).read_bytes(), (outside / "py" / f).read_bytes()
        if f == "summary.json":
            assert _without_timings(a) == _without_timings(b)
        else:
            assert a == b, f


def _cli_error(gait_bin, args, cwd) -> str:
    r = run_gait(gait_bin, args, cwd)
    assert r.returncode == 2, r.stderr
    line = [l for l in r.stderr.splitlines() if l.startswith("error: ")][-1]
    return line[len("error: "):]


def test_bad_input_raises_with_the_command_lines_message(outside, gait_bin):
    msg = _cli_error(gait_bin, ["optimize", "--subject", "nobody.toml", "--out", "x"], outside)
    with pytest.raises(gaitopt.BadInputError) as e:
        gaitopt.Subject.load("nobody.toml")
    assert str(e.value) == msg and e.value.exit_code == 2
    assert isinstance(e.value, gaitopt.GaitError)
    msg = _cli_error(gait_bin, ["optimize", "--height", "1.8", "--mass", "-5", "--out", "x"], outside)
    with pytest.raises(gaitopt.BadInputError) as e:
        gaitopt.Subject(height=1.8, mass=-5)
    assert str(e.value) == msg
    msg = _cli_error(gait_bin, ["optimize", "--height", "1.8", "--mass", "75", "--gait", "no_gait.toml", "--out", "x"], outside)
    with pytest.raises(gaitopt.BadInputError) as e:
        gaitopt.optimize(gaitopt.Subject(1.8, 75), gait="no_gait.toml", progress=False)
    assert str(e.value) == msg
    msg = _cli_error(gait_bin, ["optimize", "--height", "1.8", "--mass", "75", "--preset", "nonsense", "--out", "x"], outside)
    with pytest.raises(gaitopt.BadInputError) as e:
        gaitopt.optimize(gaitopt.Subject(1.8, 75), preset="nonsense", progress=False)
    assert str(e.value) == msg
    # A bad override is refused naming it, before solving; a value of no setting type is a ValueError.
    with pytest.raises(gaitopt.BadInputError, match="dt_max"):
        gaitopt.optimize(gaitopt.Subject(1.8, 75), dt_max=-0.01, progress=False)
    with pytest.raises(gaitopt.BadInputError, match="no_such_setting"):
        gaitopt.optimize(gaitopt.Subject(1.8, 75), no_such_setting=1, progress=False)
    with pytest.raises(ValueError, match="dt_max"):
        gaitopt.optimize(gaitopt.Subject(1.8, 75), dt_max=object(), progress=False)
    with pytest.raises(gaitopt.BadInputError, match="time_scaling"):
        gaitopt.optimize(gaitopt.Subject(1.8, 75), time_scaling="fast", progress=False)
    assert not (outside / "x").exists()


def test_a_loaded_subject_survives_a_change_of_directory(repo, tmp_path, monkeypatch):
    monkeypatch.chdir(repo)
    s = gaitopt.Subject.load("models/subjects/s02.toml")
    monkeypatch.chdir(tmp_path)
    assert s.id == "s02"
    assert gaitopt.optimize(s, max_iter=1, progress=False).subject.id == "s02"


def test_overrides_are_layered_over_the_gait_file(outside):
    s = gaitopt.Subject(1.8, 75)
    a = json.loads(gaitopt.optimize(s, max_iter=1, progress=False).file("problem.json"))
    b = json.loads(gaitopt.optimize(s, max_iter=1, progress=False, dt_max=0.02).file("problem.json"))
    assert a["config"]["dt_max"] == 0.01 and b["config"]["dt_max"] == 0.02
    assert len(b["nodes"]) < len(a["nodes"])


def test_progress_is_reported_and_can_stop_the_solve(outside):
    seen = []
    sol = gaitopt.optimize(gaitopt.Subject(1.7, 65, "female"), max_iter=4, progress=seen.append)
    assert [i.iter for i in seen] == list(range(sol.iterations)) and sol.iterations == 4
    # The callback sees what solver.csv records, bit for bit.
    lines = sol.file("solver.csv").decode().splitlines()
    cols = lines[0].split(",")
    logged = [dict(zip(cols, l.split(","))) for l in lines[1:]]
    assert [float(r["cost"]) for r in logged] == [i.cost for i in seen]
    assert [float(r["stop"]) for r in logged] == [i.stop for i in seen]
    stopped = gaitopt.optimize(gaitopt.Subject(1.7, 65, "female"), max_iter=10, progress=lambda i: i.iter < 1)
    assert stopped.status == "stopped" and stopped.iterations == 2

    def boom(i):
        raise KeyError("from the callback")

    with pytest.raises(KeyError, match="from the callback"):
        gaitopt.optimize(gaitopt.Subject(1.7, 65, "female"), max_iter=10, progress=boom)


def test_the_gil_is_released_while_solving(outside):
    done = threading.Event()
    result = {}

    def solve():
        result["sol"] = gaitopt.optimize(gaitopt.Subject(1.8, 75), max_iter=5, progress=False)
        done.set()

    th = threading.Thread(target=solve)
    ticks = 0
    th.start()
    time.sleep(0.05)
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    th.join()
    assert result["sol"].iterations == 5
    # With the GIL held for the whole solve (seconds), this thread would not have run in between.
    assert ticks > 50, ticks


def test_model_dynamics_agree_with_each_other_and_the_solution(s01_pair):
    _, sol = s01_pair
    m = sol.model()
    assert (m.nq, m.nv, m.nu) == (43, 42, 36)
    assert m.joint_names == sol.joint_names
    assert m.mass == pytest.approx(71.0, rel=1e-9)
    k = 30
    q, v = sol.q[k].copy(), sol.v[k].copy()
    rng = np.random.default_rng(0)
    a = rng.standard_normal(m.nv)
    tau = m.rnea(q, v, a)
    assert tau.shape == (42,)
    assert np.allclose(m.aba(q, v, tau), a, atol=1e-8)
    M = m.crba(q)
    assert M.shape == (42, 42) and np.allclose(M, M.T)
    b = m.rnea(q, v, np.zeros(m.nv))
    assert np.allclose(M @ a + b, tau, atol=1e-8)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    assert np.allclose(m.center_of_mass(q), sol.com[k], atol=1e-12)
    fk = m.forward_kinematics(q)
    assert set(fk) == set(m.frame_names)
    h = fk["toe_r"] if "toe_r" in fk else next(iter(fk.values()))
    assert h.shape == (4, 4) and np.allclose(h[:3, :3] @ h[:3, :3].T, np.eye(3)) and np.array_equal(h[3], [0, 0, 0, 1])
    # The same model from the subject alone, and from the written URDF.
    assert np.array_equal(gaitopt.Model.of(sol.subject).crba(q), M)
    with pytest.raises(ValueError, match="q has 3 entries"):
        m.rnea(np.zeros(3), v, a)
    with pytest.raises(ValueError, match="not finite"):
        m.crba(np.full(43, np.nan))


def test_validate_and_report(s01_pair, tmp_path, mujoco_available):
    if not mujoco_available:
        pytest.skip("MuJoCo (libmujoco.so) is not installed: Solution.validate not checked")
    _, sol = s01_pair
    f = sol.validate()
    assert f.verdict == "feasible" and f.feasible and f.reasons == []
    assert "closed_loop" in json.dumps(f.report["modes"])
    sol.save(tmp_path / "set" / sol.subject.id)
    assert (tmp_path / "set" / "s01" / "feasibility.json").is_file()
    html = gaitopt.report(tmp_path / "set")
    assert html == tmp_path / "set" / "report" / "report.html" and html.stat().st_size > 10_000


def test_progress_goes_to_tqdm_when_it_is_installed(outside, capfd):
    pytest.importorskip("tqdm", reason="tqdm is not installed: the default progress bar is not checked")
    sol = gaitopt.optimize(gaitopt.Subject(1.8, 75), max_iter=3)
    err = capfd.readouterr().err
    assert sol.iterations == 3
    assert "gaitopt" in err and "3/3" in err, err
