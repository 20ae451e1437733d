# Rules of the `report` group, generated from onis/pipeline.py (see common.smk).
for _st in PIPE.group("report"):
    onis_stage_rule(_st)
