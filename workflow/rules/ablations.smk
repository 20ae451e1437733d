# Rules of the `ablations` group, generated from onis/pipeline.py (see common.smk).
for _st in PIPE.group("ablations"):
    onis_stage_rule(_st)
