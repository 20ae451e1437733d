# Rules of the `baselines` group, generated from onis/pipeline.py (see common.smk).
for _st in PIPE.group("baselines"):
    onis_stage_rule(_st)
