# Rules of the `data` group, generated from onis/pipeline.py (see common.smk).
for _st in PIPE.group("data"):
    onis_stage_rule(_st)
