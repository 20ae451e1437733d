"""onis: One-shot Imitation in a Non-Stationary environment via multi-modal Skill (OnIS).

Reference open implementation of the ICML 2023 paper.  The package is organised in
the pipeline's data-flow order (env -> data -> clip -> skills -> dynamics ->
baselines -> evaluate -> report); see README.md and onis/pipeline.py.
"""

__version__ = "0.1.0"
