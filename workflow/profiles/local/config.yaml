# Local execution on a 2-core machine.
# Use: snakemake all --workflow-profile workflow/profiles/local [--config profile=tiny]
cores: 2
printshellcmds: true
rerun-incomplete: true
show-failed-logs: true
latency-wait: 5
