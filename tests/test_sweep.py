"""canrig sweep: seeded per run (any worker, same rows), local pool and Dask LocalCluster agree,
rerunning reproduces runs.csv byte for byte, Ctrl-C keeps what finished, bad input exits 2."""

from __future__ import annotations

import json

import pytest
from helpers import NO_PLOT

from canrig.tools.cli.main import main
from canrig.tools.run.config import resolve
from canrig.tools.sweep import SweepError, run_sweep
from canrig.tools.sweep.draw import DISTRIBUTIONS, draw, run_seed
from canrig.tools.sweep.runner import run_index

ARGS = ["--plant", "sea", "--law", "rise-fir", "--law", "rise-zvdd", "--runs", "4", "--seed", "5", "--duration", "1.7"]


def test_draws_depend_on_seed_and_index_only():
    nominal = {
        "link_inertia_kg_m2": 0.2,
        "stiffness_nm_per_rad": 21.0,
        "viscous_friction_nm_s_per_rad": 0.2,
        "coulomb_friction_nm": 0.5,
    }
    a = draw("sea", nominal, 5, 3)
    assert a == draw("sea", nominal, 5, 3) and a != draw("sea", nominal, 5, 4) and a != draw("sea", nominal, 6, 3)
    assert set(a) == {d.key for d in DISTRIBUTIONS["sea"]}
    assert 0.7 * 21 <= a["stiffness_nm_per_rad"] <= 1.3 * 21 and 0 <= a["encoder_noise_counts"] <= 2
    assert run_seed(5, 3) == run_seed(5, 3) != run_seed(5, 4)


def test_local_pool_rows_are_the_rows_of_each_index_alone(tmp_path):
    out = run_sweep(
        tmp_path / "s", plant="sea", laws=("rise-fir",), runs=3, seed=5, workers=2, duration_s=1.7, plot=False
    )
    base = resolve(None, {"plant": "sea", "law": "rise-fir", "duration_s": 1.7, "bus": "direct"}).doc
    alone = [r for i in range(3) for r in run_index(base, ("rise-fir",), 5, i)]
    assert out.rows == alone
    assert all(r["completed"] == 1 for r in out.rows)


def test_rerun_reproduces_runs_csv_and_dask_agrees(tmp_path, capsys):
    pytest.importorskip("distributed")
    assert main(["sweep", *ARGS, "--out", str(tmp_path / "a"), "--quiet"]) == 0
    assert main(["sweep", *ARGS, "--out", str(tmp_path / "b"), "--quiet", "--no-plot"]) == 0
    assert main(["sweep", *ARGS, "--out", str(tmp_path / "c"), "--cluster", "local", "--workers", "2", "--quiet"]) == 0
    first = (tmp_path / "a" / "runs.csv").read_bytes()
    assert first == (tmp_path / "b" / "runs.csv").read_bytes() == (tmp_path / "c" / "runs.csv").read_bytes()
    assert (tmp_path / "a" / "sweep.png").stat().st_size > 0 and not (tmp_path / "b" / "sweep.png").exists()
    s = json.loads((tmp_path / "c" / "sweep.json").read_text())
    assert s["executor"].startswith("Dask LocalCluster") and s["runs_done"] == 4 and not s["interrupted"]
    for law in ("rise-fir", "rise-zvdd"):
        e = s["per_law"][law]
        assert e["runs"] == 4 and e["faulted"] + e["completed"] == 4
        for key in ("residual_deg", "settling_time_s", "peak_torque_nm"):
            assert set(e[key]) >= {"p5", "p50", "p95"}
    lines = first.decode().splitlines()
    assert len(lines) == 1 + 4 * 2 and lines[0].startswith("index,law,run_seed,link_inertia_kg_m2")
    assert "rise-zvdd" in capsys.readouterr().out


def test_ctrl_c_keeps_what_finished(tmp_path):
    seen = []

    def progress(done, total, _elapsed):
        seen.append(done)
        if done == 2:
            raise KeyboardInterrupt

    out = run_sweep(
        tmp_path,
        plant="sea",
        laws=("rise-fir",),
        runs=8,
        seed=1,
        workers=1,
        duration_s=1.0,
        progress=progress,
        plot=False,
    )
    assert out.interrupted and out.exit_code == 130
    s = json.loads((tmp_path / "sweep.json").read_text())
    assert s["interrupted"] and s["runs_done"] == 2
    assert len((tmp_path / "runs.csv").read_text().splitlines()) == 1 + 2


def test_bad_input_exits_2(tmp_path, capsys):
    assert main(["sweep", "--plant", "sea", "--law", "atan", "--runs", "2", "--out", str(tmp_path)]) == 2
    assert "atan" in capsys.readouterr().err
    with pytest.raises(SweepError):
        run_sweep(tmp_path, plant="sea", laws=("rise-fir",), runs=0, seed=0)
    with pytest.raises(SweepError, match="--cluster-timeout 0: must be > 0 s"):
        run_sweep(tmp_path, plant="sea", laws=("rise-fir",), runs=1, seed=0, cluster="tcp://x:1", cluster_timeout_s=0)
    capsys.readouterr()
    unreachable = ["sweep", "--runs", "1", "--cluster", "tcp://127.0.0.1:1", "--cluster-timeout", "0.5"]
    assert main([*unreachable, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "tcp://127.0.0.1:1" in err and "(--cluster-timeout 0.5 s)" in err, err
    with pytest.raises(SystemExit) as exited:
        main([*unreachable[:-1], "0", "--out", str(tmp_path)])
    assert exited.value.code == 2 and "--cluster-timeout" in capsys.readouterr().err


def test_the_arm_sweeps_too(tmp_path):
    out = run_sweep(tmp_path, plant="arm2", laws=("atan",), runs=2, seed=0, workers=1, duration_s=1.0)
    assert out.rows[0]["completed"] == 1 and "residual_deg_1" in out.rows[0] and "base_inertia_kg_m2" in out.rows[0]
    assert (tmp_path / "sweep.png").exists()


def test_a_sweep_run_honours_run_profile_and_controller_drive(tmp_path):
    """A sweep's run is ``canrig run``'s lockstep run: the bring-up of ``[run] profile`` and
    ``[controller.drive]`` (here a CiA 402 drive rated 80 Nm, so 1 per mille of torque is 0.08 Nm
    and the commands are quantised eight times coarser) reaches it, as it reaches ``canrig run``."""
    from canrig.tools.run import session
    from canrig.tools.sweep.runner import run_one

    cfg = tmp_path / "cia402.toml"
    cfg.write_text('[run]\nprofile = "cia402"\n\n[controller.drive]\nrated_torque_mnm = 80000\n')
    flags = {"plant": "sea", "law": "rise-fir", "duration_s": 1.7}
    cia402 = resolve(cfg, flags)
    swept = run_one(cia402.doc)
    ran = session.run(cia402, tmp_path / "run", options=NO_PLOT).metrics["joints"][0]
    assert swept["completed"] == 1
    assert (swept["peak_torque_nm"], swept["settling_time_s"]) == (ran["peak_torque_nm"], ran["settling_time_s"])
    default = run_one(resolve(None, flags).doc)
    assert default["peak_torque_nm"] != swept["peak_torque_nm"]
