"""The package as a user installs it: a wheel in a fresh venv, run outside any checkout.

The venv sees this suite's third-party packages through a path entry (installing numpy, mujoco
and build123d again would take minutes), but not its editable dummyarm: a plain path entry runs
no .pth file, so the editable install's finder stays out, and the test checks that `dummyarm`
is imported from the wheel.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DATA_FILES = (
    "dummyarm/data/params.toml",
    "dummyarm/robot/can/dbc/piper.dbc",
    "dummyarm/robot/can/dbc/generic_pose.dbc",
    "dummyarm/robot/fri/fri.proto",
    "dummyarm/reproduce/paper_table1.json",
    "dummyarm/twin/dummy_inertials.json",
    "dummyarm/data/print.ini",
)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    # Built from a copy of the working tree's files: an in-tree build would leave build/lib in the
    # checkout, and a module deleted since would then still ship in the next wheel.
    src, out = tmp_path_factory.mktemp("src"), tmp_path_factory.mktemp("wheel")
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=REPO,
        check=True,
        capture_output=True,
    ).stdout.decode()
    for name in filter(None, listed.split("\0")):
        if (REPO / name).exists() or (REPO / name).is_symlink():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, src / name, follow_symlinks=False)
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(out), str(src)],
        check=True,
        cwd=out,
    )
    (whl,) = out.glob("dummyarm-*.whl")
    return whl


@pytest.fixture(scope="module")
def wheel_venv(wheel, tmp_path_factory) -> Path:
    env_dir = tmp_path_factory.mktemp("venv")
    venv.EnvBuilder(with_pip=False).create(env_dir)
    pip = [sys.executable, "-m", "pip", "--python", str(env_dir / "bin" / "python")]
    subprocess.run([*pip, "install", "-q", "--no-deps", "--no-index", str(wheel)], check=True)
    site = Path(
        subprocess.check_output(
            [str(env_dir / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
            text=True,
        ).strip()
    )
    (site / "suite_third_party.pth").write_text(sysconfig.get_path("purelib") + "\n", encoding="utf-8")
    return env_dir


def _run(env_dir: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("DUMMYARM_", "PYTHON"))}
    return subprocess.run(list(args), cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def test_the_wheel_carries_its_data_files(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert set(DATA_FILES) <= names, set(DATA_FILES) - names
    assert not [n for n in names if n.startswith(("tests/", "hardware/", "firmware/"))]


def test_twin_run_and_estimate_from_the_wheel_outside_the_checkout(wheel_venv, tmp_path):
    py, cli = str(wheel_venv / "bin" / "python"), str(wheel_venv / "bin" / "dummyarm")
    where = _run(
        wheel_venv, tmp_path, py, "-c", "import dummyarm.params as p; print(p.__file__, p.load().source)"
    )
    assert where.returncode == 0, where.stderr
    module_file, params_file = (Path(s) for s in where.stdout.split())
    assert module_file.is_relative_to(wheel_venv) and params_file.is_relative_to(wheel_venv)

    # 40 % of joint speed, as `reproduce` runs it: the same quasi-static path in ~10 s, not ~60.
    twin_args = ["twin", "run", "--l1", "300", "--l2", "200", "--speed-fraction", "0.4", "--out", "s1"]
    twin = _run(wheel_venv, tmp_path, cli, *twin_args)
    assert twin.returncode == 0, twin.stderr
    est = _run(wheel_venv, tmp_path, cli, "estimate", "s1", "--method", "fit", "--json")
    assert est.returncode == 0, est.stderr
    (fit,) = json.loads(est.stdout)
    truth = json.loads((tmp_path / "s1" / "truth.json").read_text(encoding="utf-8"))
    assert abs(fit["l1_mm"] - truth["l1_mm"]) < 5 and abs(fit["l2_mm"] - truth["l2_mm"]) < 2, fit
    assert (tmp_path / "s1" / "session.rrd").stat().st_size > 0


def test_the_firmware_path_says_how_to_build_it(wheel_venv, tmp_path):
    cli = str(wheel_venv / "bin" / "dummyarm")
    r = _run(wheel_venv, tmp_path, cli, "twin", "run", "--dummy-link", "firmware", "--no-rrd", "--out", "s2")
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "make firmware sim" in lines[0] and "DUMMYARM_FIRMWARE_BUILD" in lines[0], (
        r.stderr
    )
    assert not (tmp_path / "s2").exists() or not any((tmp_path / "s2").iterdir())
