# Rules of the `skills` group, generated from onis/pipeline.py (see common.smk).
for _st in PIPE.group("skills"):
    onis_stage_rule(_st)
