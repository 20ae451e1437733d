# Rules of the `clip` group, generated from onis/pipeline.py (see common.smk).
for _st in PIPE.group("clip"):
    onis_stage_rule(_st)
