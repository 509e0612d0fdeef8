"""The built wheel works on its own: the README's quick start from an installed wheel.

The wheel is installed with ``pip install --target`` into a fresh folder and run
with ``python -S`` and ``PYTHONPATH=<folder>:<site-packages>``: without the
``site`` module no ``.pth`` file runs, so the editable install of the checkout
(a meta-path finder set up by a ``.pth``) cannot shadow the wheel, and the
working directory is a fresh temporary folder, not the checkout.
"""

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    if shutil.which("git") is None:
        pytest.skip("git is needed to copy the checkout")
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"  # a clean copy of the tracked files, as a user's download would be
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        if (ROOT / f).is_file():
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, src / f)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", str(src), "-w",
                    str(tmp / "dist")], check=True, capture_output=True)
    wheel = next((tmp / "dist").glob("gcrl_ltl-*.whl"))
    target = tmp / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                    str(target), str(wheel)], check=True, capture_output=True)
    return target


def _run(target: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(target),
                                                        sysconfig.get_paths()["purelib"],
                                                        sysconfig.get_paths()["platlib"]])}
    env.pop("GCRL_LTL_CHECKPOINTS", None)
    return subprocess.run([sys.executable, "-S", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600)


def test_the_wheel_holds_the_weights_and_runs_the_quick_start(installed, tmp_path):
    code = "import gcrl_ltl, planner; print(gcrl_ltl.__file__); print(planner.__file__)"
    where = _run(installed, "-c", code, cwd=tmp_path)
    assert where.returncode == 0, where.stderr
    assert all(line.startswith(str(installed)) for line in where.stdout.split()), where.stdout
    assert (installed / "gcrl_ltl" / "checkpoints" / "letters.npz").is_file()
    assert (installed / "gcrl_ltl" / "py.typed").is_file()

    hoa = _run(installed, "-m", "gcrl_ltl", "translate", "GF(y & XF w) & G !r", cwd=tmp_path)
    assert hoa.returncode == 0 and hoa.stdout.startswith("HOA: v1"), hoa.stderr
    plan = _run(installed, "-m", "gcrl_ltl", "plan", "!j U (w & (!y U r))", "--props",
                "j,r,w,y", "--exclusive", cwd=tmp_path)
    assert plan.returncode == 0 and "reach" in plan.stdout, plan.stderr
    run = _run(installed, str(installed / "bin" / "gcrl-ltl"), "run", "letters",
               "F(a & F(b & F c)) & G !d", "--episodes", "8", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "success rate" in run.stdout and "Failed to import" not in run.stdout
