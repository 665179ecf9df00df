"""The cluster path on a real one-node SLURM on localhost (marker ``slurm``, opt-in:
``python -m pytest -m slurm``; .ci/run runs it after the default set).

The module's fixture installs Debian's slurmctld, slurmd, slurm-client and munge where they are
missing (as root, with apt-get), starts munged, slurmctld and slurmd with a minimal slurm.conf in
a temporary folder, and at the end cancels what it submitted and stops each daemon by its pid;
where SLURM cannot be had (not root, no apt-get, no network) every test is skipped, saying why.
The scripts are written and submitted as the README calls the tools: the environment's
``bin/shearband`` by its path, the environment not activated (its ``bin/`` not on PATH).  LAMMPS
runs the tiny scene on 2 ranks, its production cut to MAX_TIME (under a minute each run).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slurm

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(sys.executable).parent               # the environment's bin/ (README: .venv/bin/shearband)
SHEARBAND = HERE / "shearband"
SCENE = ROOT / "inputs" / "dem-bb-tiny.toml"
PACKAGES = ["slurmctld", "slurmd", "slurm-client", "munge"]
TOOLS = ["slurmctld", "slurmd", "sbatch", "sinfo", "squeue", "scontrol", "scancel", "munged"]
#: Seconds a job of the tiny scene may take (under a minute on 2 idle cores, 7 min beside another run).
JOB_TIMEOUT = 1800
#: The tiny scene's production limit in these runs (60 in the scene): the runs stay short.
MAX_TIME = 20.0


def _which(name):
    return shutil.which(name, path=os.environ.get("PATH", "") + ":/usr/sbin:/sbin")


def _install_or_skip():
    if all(_which(t) for t in TOOLS):
        return
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        pytest.skip(f"SLURM is not installed and cannot be here (needs root and apt-get): {', '.join(PACKAGES)}")
    cmd = "apt-get update -qq && apt-get install -y -qq --no-install-recommends " + " ".join(PACKAGES)
    p = subprocess.run(["sh", "-c", cmd], capture_output=True, text=True, timeout=900,
                       env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"})
    if p.returncode != 0 or not all(_which(t) for t in TOOLS):
        last = (p.stderr.strip().splitlines() or ["the tools are still missing"])[-1]
        pytest.skip(f"could not install {', '.join(PACKAGES)}: {last}")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pid(path: Path, timeout: float = 30.0) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            return int(path.read_text().split()[0])
        except (OSError, ValueError, IndexError):
            time.sleep(0.2)
    raise RuntimeError(f"no pid file {path}")


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def _stop(pid: int) -> None:
    """SIGTERM, then SIGKILL after 20 s."""
    for sig, wait in ((signal.SIGTERM, 20.0), (signal.SIGKILL, 5.0)):
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            return
        t0 = time.monotonic()
        while _alive(pid) and time.monotonic() - t0 < wait:
            time.sleep(0.2)
        if not _alive(pid):
            return


CONF = """ClusterName=shearband-test
SlurmctldHost={host}(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={d_port}
AuthType=auth/munge
AuthInfo=socket={D}/munge/socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation={D}/ctld
SlurmdSpoolDir={D}/d
SlurmctldPidFile={D}/slurmctld.pid
SlurmdPidFile={D}/slurmd.pid
SlurmctldLogFile={D}/slurmctld.log
SlurmdLogFile={D}/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory=1000 State=UNKNOWN
PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP
"""


class Slurm:
    """The running one-node SLURM: ``env`` (SLURM_CONF set; PATH without the environment's
    bin/), the jobs submitted (cancelled at the end), the state folder."""

    def __init__(self, D: Path, env: dict):
        self.D, self.env, self.jobs = D, env, []

    def run(self, *cmd, **kw) -> subprocess.CompletedProcess:
        return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=self.env,
                              timeout=kw.pop("timeout", 120), **kw)

    def wait(self, job: str, timeout: float = JOB_TIMEOUT) -> list[dict]:
        """Wait until every task of ``job`` has ended; their scontrol records."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            p = self.run("scontrol", "show", "job", "-o", job)
            recs = [dict(re.findall(r"(\w+)=(\S*)", ln)) for ln in p.stdout.splitlines() if ln.strip()]
            if recs and all(r.get("JobState") not in ("PENDING", "RUNNING", "CONFIGURING", "COMPLETING")
                            for r in recs):
                return recs
            time.sleep(2)
        raise AssertionError(f"job {job} still not done after {timeout} s: {p.stdout}")


@pytest.fixture(scope="module")
def slurm():
    if sys.platform != "linux":
        pytest.skip("a local SLURM needs Linux")
    _install_or_skip()
    if os.geteuid() != 0:
        pytest.skip("starting munged, slurmctld and slurmd needs root")
    D = Path(tempfile.mkdtemp(prefix="shearband-slurm-"))
    D.chmod(0o755)                     # the munge user reaches its socket through it
    pids, s = [], None
    try:
        for sub in ("ctld", "d", "munge"):
            (D / sub).mkdir()
        (D / "munge" / "munge.key").write_bytes(os.urandom(1024))
        subprocess.run(["chown", "-R", "munge:munge", str(D / "munge")], check=True)
        (D / "munge").chmod(0o700)
        (D / "munge" / "munge.key").chmod(0o400)
        subprocess.run(["runuser", "-u", "munge", "--", _which("munged"), f"--key-file={D}/munge/munge.key",
                        f"--socket={D}/munge/socket", f"--pid-file={D}/munge/munged.pid",
                        f"--log-file={D}/munge/munged.log", f"--seed-file={D}/munge/seed", "-f"],
                       check=True, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       timeout=30)
        pids.append(_pid(D / "munge" / "munged.pid"))
        conf = D / "slurm.conf"
        conf.write_text(CONF.format(D=D, host=socket.gethostname().split(".")[0], ctld_port=_free_port(),
                                    d_port=_free_port(), cpus=len(os.sched_getaffinity(0))))
        env = {**os.environ, "SLURM_CONF": str(conf), "PYTHONPATH": str(ROOT),  # this checkout's code in the jobs
               "PATH": ":".join(p for p in os.environ["PATH"].split(":") if p and Path(p).resolve() != HERE.resolve())}
        env.pop("SHEARBAND_LMP", None)
        for daemon, pidfile in (("slurmctld", D / "slurmctld.pid"), ("slurmd", D / "slurmd.pid")):
            subprocess.run([_which(daemon), "-f", str(conf)], check=True, env=env, stdin=subprocess.DEVNULL,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60)
            pids.append(_pid(pidfile))
        s = Slurm(D, env)
        t0 = time.monotonic()
        while s.run("sinfo", "-h", "-o", "%T").stdout.strip() != "idle":
            if time.monotonic() - t0 > 60:
                raise RuntimeError("the node is not idle after 60 s: " + (D / "slurmd.log").read_text()[-2000:])
            time.sleep(0.5)
        yield s
    finally:
        if s is not None and s.jobs:
            s.run("scancel", *s.jobs)
            t0 = time.monotonic()
            while s.run("squeue", "-h").stdout.strip() and time.monotonic() - t0 < 60:
                time.sleep(1)
        for pid in reversed(pids):     # slurmd, slurmctld (its slurmscriptd goes with it), munged
            _stop(pid)
        shutil.rmtree(D, ignore_errors=True)


def _grids(log: Path) -> list[int]:
    return [int(a) * int(b) * int(c) for a, b, c in
            re.findall(r"^\s*(\d+) by (\d+) by (\d+) MPI processor grid", log.read_text(), re.M)]


def test_a_request_the_partition_cannot_hold_is_refused_at_submission(slurm, tmp_path):
    cpus = len(os.sched_getaffinity(0))
    p = slurm.run(SHEARBAND, "slurm", SCENE, "--ntasks", cpus + 1, "--out", tmp_path / "o", cwd=ROOT)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "--ntasks" in p.stderr and f"at most {cpus}" in p.stderr and "debug" in p.stderr
    assert not (tmp_path / "o").exists()


def test_srun_without_the_mpi_plugin_fails_loudly(slurm, tmp_path):
    """SLURM's MpiDefault=none with the pip-installed MPICH: `srun -n 2` starts two one-rank
    LAMMPS runs in one folder; the run stops at its first segment boundary, saying so."""
    run = tmp_path / "run"
    cmd = f"{SHEARBAND} dem run {SCENE} --np 2 --launcher 'srun -n 2' --out {run} --exact-out --no-progress"
    p = slurm.run("sbatch", "--parsable", "-n", "2", "-o", tmp_path / "job.out", "--wrap", cmd, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    job = p.stdout.strip().split(";")[0]
    slurm.jobs.append(job)
    (rec,) = slurm.wait(job, timeout=600)
    out = (tmp_path / "job.out").read_text()
    assert rec["JobState"] == "FAILED" and rec["ExitCode"] == "1:0", (rec, out)
    err = [ln for ln in out.splitlines() if ln.startswith("shearband")]
    assert len(err) == 1 and "the launcher 'srun -n 2' did not start one 2-rank LAMMPS run" in err[0], out
    assert "1 by 1 by 1" in err[0]
    assert not (run / "summary.json").exists()


def test_the_tiny_scene_as_the_readme_calls_it(slurm, tmp_path):
    scene = tmp_path / SCENE.name
    scene.write_text(SCENE.read_text().replace("max_time = 60.0", f"max_time = {MAX_TIME}"))
    assert f"max_time = {MAX_TIME}" in scene.read_text()
    out = tmp_path / "OUT"
    p = slurm.run(SHEARBAND, "slurm", scene, "--ntasks", 2, "--out", out, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    p = slurm.run("bash", out / "submit.sh", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    array, gather = re.search(r"array job (\d+) .*gather job (\d+)", p.stdout).groups()
    slurm.jobs += [array, gather]
    (task,) = slurm.wait(array)
    (gathered,) = slurm.wait(gather)
    logs = {f.name: f.read_text() for f in (out / "logs").glob("*.out")}
    assert task["JobState"] == "COMPLETED" and task["ExitCode"] == "0:0", (task, logs)
    assert gathered["JobState"] == "COMPLETED" and gathered["ExitCode"] == "0:0", (gathered, logs)
    assert (out / "gathered" / "sweep.md").is_file()

    (report,) = (out / "results").iterdir()
    log = report / "run" / "log.lammps"
    assert _grids(log) and set(_grids(log)) == {2}, log.read_text()[:3000]   # one LAMMPS run of 2 ranks
    assert re.search(r"Loop time of .* on 2 procs", log.read_text())

    (task_log,) = [text for name, text in logs.items() if name.startswith("shearband-") and "gather" not in name]
    assert "\r" not in task_log
    progress = [ln for ln in task_log.splitlines() if "run: t =" in ln]
    assert any("production" in ln and re.search(r"s/p = [\d.]+ ± [\d.]+", ln) for ln in progress), task_log

    # the same scene outside SLURM, on 2 ranks of the environment's mpirun: the same run
    ref = subprocess.run([str(SHEARBAND), "dem", "run", str(scene), "--np", "2", "--out", str(tmp_path / "ref"),
                          "--exact-out", "--no-progress"], capture_output=True, text=True, env=slurm.env,
                         timeout=JOB_TIMEOUT)
    assert ref.returncode == 0, ref.stderr
    mine = json.loads((report / "run" / "summary.json").read_text())["stress_ratio"]
    theirs = json.loads((tmp_path / "ref" / "summary.json").read_text())["stress_ratio"]
    assert mine["mean"] == theirs["mean"] and mine["se"] == theirs["se"]
