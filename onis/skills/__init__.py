"""Semantic skills (paper Sec. 3.2, Appendix B): S-OnIS and U-OnIS skill sequence
encoders (``s_onis``, ``u_onis``), skill labelling of the train data (``labels``), the
semantic skill decoder Phi_dec (``decoder``) and their evaluation on the eval-task
demonstrations (``evaluate``).  Shared conventions (windows, ground truth, skill-done
labels) are documented in ``onis.skills.windows``.

Stages (``onis/pipeline.py``, group ``skills``): ``train_s_onis``, ``train_u_onis``,
``label_skills_{s_onis,u_onis}``, ``train_skill_decoder_{s_onis,u_onis}``, ``eval_skills``.
"""
