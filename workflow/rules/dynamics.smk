# Rules of the `dynamics` group, generated from onis/pipeline.py (see common.smk).
for _st in PIPE.group("dynamics"):
    onis_stage_rule(_st)
