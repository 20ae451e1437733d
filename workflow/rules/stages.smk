# Every pipeline stage as a Snakemake rule: onis/pipeline.py holds the stage list (the main
# stages and the copies of every variant, onis/variants.py); this file turns each into a rule.
# Do not write rules by hand for pipeline stages: add a Stage (or a Variant) instead.
#
# input: the stage's named inputs (Snakemake named inputs, the same names as the command's
# flags).  threads: set explicitly from the stage; Snakemake exports OMP_NUM_THREADS etc. =
# threads for the job, and the command passes the same number as `--threads` so that `onis`
# behaves the same when DVC or a person runs it.  params.onis_params_hash makes Snakemake's
# "params" rerun trigger fire when the params.yaml keys the stage reads (and its variant's
# overrides) change; DVC's `params:` does the same.


def onis_stage_rule(st):
    if st.is_aggregate:
        rule:
            name: st.name
            localrule: True
            input: **PIPE.sm_inputs(st)
        return
    rule:
        name: st.name
        localrule: st.local
        input: **PIPE.sm_inputs(st)
        output: PIPE.sm_outputs(st)
        log: PIPE.sm_log(st)
        threads: st.threads
        params: onis_params_hash=PIPE.params_hash(st)
        shell: PIPE.sm_shell(st)


for _st in PIPE.stages:
    onis_stage_rule(_st)
