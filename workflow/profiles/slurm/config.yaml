# SLURM execution via snakemake-executor-plugin-slurm (tested: tests/test_slurm.py runs the
# front of the tiny DAG through this profile on a one-node cluster on localhost).
#   pip install -e '.[slurm]'
#   snakemake all --workflow-profile workflow/profiles/slurm --config profile=paper
# Without slurmdbd (no job accounting) add `slurm-status-command: squeue` (and a MinJobAge
# of an hour or more in slurm.conf); without accounts, `slurm-no-account: true`.
# Each job is submitted with sbatch; rules marked `localrule` (index_data, report,
# aggregates) run on the submit host.  Adjust partition/account to your cluster.  The
# repository (and its .venv) must be on a shared file system visible to the nodes;
# jobs call `onis` from the venv that runs Snakemake.
executor: slurm
jobs: 64
latency-wait: 60
rerun-incomplete: true
printshellcmds: true
retries: 1
default-resources:
  slurm_partition: "cpu"        # e.g. your CPU partition
  slurm_account: ""             # e.g. your project account
  runtime: 120                  # minutes
  mem_mb: 8000
  cpus_per_task: 1
set-resources:
  generate_data:
    runtime: 240
    mem_mb: 8000
# a GPU stage, e.g. (rule names: `snakemake --list-rules`):
#  train_transfer_s_onis:
#    slurm_partition: "gpu"
#    slurm_extra: "'--gres=gpu:1'"
