"""Dynamics-aware skill transfer (paper Sec. 3.3, Algorithm 1).

* :mod:`.dynamics_encoder`: psi_enc = q o psi^c_enc over H0-step sub-trajectories, and the
  inverse dynamics decoder psi_dec;
* :mod:`.skill_transfer`: the skill transfer policy pi_tr(s_t, z_t, h^q_t) -> a_t;
* :mod:`.sampling`: sub-trajectories and the positive-pair strategies of the temporal
  contrast ablation (Fixed+-N, Random+-N, Random+-T);
* :mod:`.train`: joint training of the three modules exactly as Algorithm 1.

Submodules are imported where used (``onis.config`` reads ``sampling.PAIR_STRATEGIES``
without loading torch).
"""
