"""A real SLURM run: a single-node SLURM cluster on localhost (Debian's
``slurmctld`` / ``slurmd`` / ``munge``, started here under a private config, ports and
munge socket, stopped at the end), and the front of the ``tiny`` DAG -- every dataset, the
index, the domain CLIP corpus and training, the backbone record and the frame embeddings --
run through ``workflow/profiles/slurm`` with Snakemake's SLURM executor plugin: each job is
an ``sbatch`` submission.  The outputs must hash the same as the local run's (the session's
tiny run).  The rest of the DAG runs the same commands under the same executor; it is left
out only for time (docs/pipeline.md, "Execution profiles, SLURM, GPU").

Skips, saying why, where the SLURM daemons, munge or the plugin are missing or the test is
not root (``.ci/run`` installs them where it can: root and apt).
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from conftest import ROOT, copy_repo, run, tool
from onis.utils.io import file_sha256

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

DAEMONS = ("munged", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo")
# the front of the DAG: every job kind (wildcard, threads=2, local rules) in a few minutes
TARGETS = ("results/data/index.json", "results/clip/backbone.json", "results/clip/emb_annotated.h5",
           "results/clip/emb_eval_demos.h5", "results/clip/emb_val_demos.h5")


def _why_not() -> str | None:
    missing = [d for d in DAEMONS if not (shutil.which(d) or os.path.exists(f"/usr/sbin/{d}"))]
    if missing:
        return f"SLURM / munge not installed ({', '.join(missing)} missing; Debian: slurmctld slurmd slurm-client munge)"
    if importlib.util.find_spec("snakemake_executor_plugin_slurm") is None:
        return "snakemake-executor-plugin-slurm is not installed (pip install -e '.[test]')"
    if os.geteuid() != 0:
        return "the local cluster runs its daemons as root (SlurmUser=root)"
    return None


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _exe(name: str) -> str:
    return shutil.which(name) or f"/usr/sbin/{name}"


SYSTEM_CONF = Path("/etc/slurm/slurm.conf")
SLURM_CONF = """\
ClusterName=onistest
SlurmctldHost={host}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket={d}/munge.socket
StateSaveLocation={d}/state
SlurmdSpoolDir={d}/spool
SlurmctldPidFile={d}/slurmctld.pid
SlurmdPidFile={d}/slurmd.pid
SlurmctldLogFile={d}/slurmctld.log
SlurmdLogFile={d}/slurmd.log
SlurmctldPort={ctld_port}
SlurmdPort={d_port}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
MinJobAge=3600
ReturnToService=2
MpiDefault=none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
NodeName={host} CPUs={cpus} RealMemory={mem} State=UNKNOWN
PartitionName=onis Nodes={host} Default=YES MaxTime=INFINITE State=UP
"""


@pytest.fixture
def slurm_cluster(tmp_path_factory):
    """A one-node cluster; yields the environment that points the SLURM tools at it."""
    why = _why_not()
    if why:
        pytest.skip(why)
    d = tmp_path_factory.mktemp("slurm")
    for sub in ("state", "spool"):
        (d / sub).mkdir()
    host = socket.gethostname().split(".")[0]
    cpus = os.cpu_count() or 2
    # the job steps' srun reads the compiled-in /etc/slurm/slurm.conf (the SLURM jobstep plugin
    # drops SLURM_CONF from a step's environment), as on a real cluster: written here only
    # where there is none, and removed at the end
    conf = SYSTEM_CONF
    if conf.exists():
        pytest.skip(f"{conf} exists: this machine has a SLURM config of its own; not touching it")
    conf.parent.mkdir(parents=True, exist_ok=True)
    conf.write_text("# written by onis tests/test_slurm.py (removed at its end)\n" +
                    SLURM_CONF.format(host=host, d=d, ctld_port=_port(), d_port=_port(), cpus=cpus, mem=8000))
    env = dict(os.environ, SLURM_CONF=str(conf))
    pids = []
    try:
        run([_exe("munged"), f"--socket={d}/munge.socket", f"--pid-file={d}/munged.pid",
             f"--log-file={d}/munged.log", f"--seed-file={d}/munge.seed", "--force"], cwd=d, env=env)
        pids.append(d / "munged.pid")
        run([_exe("slurmctld")], cwd=d, env=env)
        pids.append(d / "slurmctld.pid")
        run([_exe("slurmd")], cwd=d, env=env)
        pids.append(d / "slurmd.pid")
        deadline = time.time() + 60
        while True:
            p = subprocess.run([_exe("sinfo"), "-h", "-o", "%t"], env=env, capture_output=True, text=True)
            if p.returncode == 0 and p.stdout.strip() in ("idle", "mix", "alloc"):
                break
            if time.time() > deadline:
                logs = "\n".join(f.read_text()[-2000:] for f in (d / "slurmctld.log", d / "slurmd.log") if f.exists())
                pytest.fail(f"the local SLURM cluster did not come up: {p.stdout} {p.stderr}\n{logs}")
            time.sleep(0.5)
        yield {"SLURM_CONF": str(conf)}
    finally:
        for pidfile in reversed(pids):     # our daemons only, by the PIDs they wrote
            try:
                os.kill(int(pidfile.read_text().split()[0]), signal.SIGTERM)
            except (OSError, ValueError):
                pass
        conf.unlink(missing_ok=True)


def _slurm_profile(dst: Path) -> Path:
    """workflow/profiles/slurm with this cluster's partition, no account (no slurmdbd here), job
    status from squeue (no accounting) and a short first status check."""
    prof = yaml.safe_load((ROOT / "workflow/profiles/slurm/config.yaml").read_text())
    prof["default-resources"].update(slurm_partition="onis", mem_mb=2000, runtime=30)
    prof["default-resources"].pop("slurm_account", None)
    for rule in prof.get("set-resources") or {}:
        prof["set-resources"][rule].update(mem_mb=2000)
    prof.update({"jobs": 4, "latency-wait": 10, "slurm-no-account": True, "slurm-status-command": "squeue",
                 "slurm-init-seconds-before-status-checks": 2, "seconds-between-status-checks": 2})
    dst.mkdir(parents=True)
    (dst / "config.yaml").write_text(yaml.safe_dump(prof, sort_keys=False))
    return dst


def test_tiny_front_through_slurm_hashes_as_local(tiny_run, slurm_cluster, tmp_path):
    local, env, _ = tiny_run
    repo = copy_repo(tmp_path / "repo")
    env = {**env, **slurm_cluster, "PYTHONPATH": str(repo), "ONIS_MLFLOW": "0"}
    profile = _slurm_profile(tmp_path / "profile")
    t0 = time.time()
    p = run([tool("snakemake"), *TARGETS, "--workflow-profile", str(profile), "--config", "profile=tiny"],
            cwd=repo, env=env, timeout=2400)
    wall = time.time() - t0
    out = p.stdout + p.stderr
    submitted = out.count("has been submitted with SLURM jobid")
    assert submitted >= 8, out[-4000:]                  # the jobs went through sbatch, not the local host
    outs = sorted(f.relative_to(repo) for f in (repo / "results").rglob("*.h5")) + \
        [Path("results/clip/domain.pt"), Path("results/clip/domain_metrics.json")]
    assert len(outs) >= 9
    differ = [str(f) for f in outs if file_sha256(repo / f) != file_sha256(local / f)]
    assert not differ, f"outputs of the SLURM run differ from the local run's: {differ}"
    print(f"SLURM run of the tiny DAG's front: {submitted} sbatch jobs, {wall:.0f} s")
