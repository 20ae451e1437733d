# Rules of the `evaluate` group, generated from onis/pipeline.py (see common.smk).
for _st in PIPE.group("evaluate"):
    onis_stage_rule(_st)
