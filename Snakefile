# onis pipeline (Snakemake).  Stages are defined once, in onis/pipeline.py (variants in
# onis/variants.py); workflow/rules/stages.smk turns each into a rule, and dvc.yaml is
# rendered from the same module (`onis dvc-yaml`).  Profile: `snakemake -j2 all --config
# profile=tiny` (default: the `profile` key of params.yaml).  Execution profiles:
# workflow/profiles/{local,slurm}.
import os
import sys

# Jobs call the `onis` console script: make the one next to this interpreter (the venv
# running Snakemake) win, even when the venv is not activated.
os.environ["PATH"] = os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", "")
os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
os.environ.setdefault("MUJOCO_GL", "egl")
# Jobs spool their MLflow runs; one flush logs them all when the workflow ends (onis/tracking.py)
os.environ.setdefault("ONIS_MLFLOW_FLUSH", "defer")

configfile: "params.yaml"

from onis.pipeline import Pipeline

PIPE = Pipeline.from_params("params.yaml", profile=config.get("profile"))
# each rule also reads its stage's params stamp: a changed params hash reruns the stage even
# where Snakemake has no record of the params (outputs made by DVC, then `onis sync`)
PIPE.write_params_stamps()

wildcard_constraints:
    cfg=r"\d+",

include: "workflow/rules/stages.smk"


rule all:
    default_target: True
    localrule: True
    input:
        PIPE.all_targets(),


onsuccess:
    shell("onis track-flush")

onerror:
    shell("onis track-flush")
