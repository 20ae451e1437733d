# onis parameters: every hyperparameter of the pipeline lives here.
#
# The base sections below are the *paper* values (Appendix A/B of the OnIS paper).
# A profile (`profiles.<name>`) is a nested override of the base: dicts merge key by
# key, lists and scalars replace.  The active profile is, in order of precedence:
#   `onis ... --profile NAME`  >  env ONIS_PROFILE  >  the `profile` key below;
# for Snakemake: `snakemake ... --config profile=NAME` (the rules pass it to `onis`).
# Every key is validated by onis/config.py (unknown keys, types, ranges, choices).
profile: quick

# Multi-stage Meta-world scene (read by onis.envs / onis.data).
env:
  subtasks: [slide puck, close drawer, push button, open door]
  max_steps_per_subtask: 150
  w_scale: 0.8          # units of w_t in the action space (see onis/envs/dynamics.py)
  jitter: 0.02          # per-episode object position jitter (m)
  camera: scene

# Hidden dynamics, paper eqn (nonstationarity): w_t = m + 0.25 b sin(rho_t).
dynamics:
  # the 13 stationary training configs (b = 0); config id = index in this list
  train_m: [-0.3, -0.25, -0.2, -0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3]
  # b ~ U[lo, hi] per evaluation episode, per non-stationarity level
  levels:
    stationary: [0.0, 0.0]
    low: [1.0, 1.3333]
    medium: [1.3333, 1.6667]
    high: [1.6667, 2.0]
  eval_m: [-0.45, 0.45]   # m ~ U[lo, hi] per evaluation episode

# Expert datasets (paper: 16 train tasks x 15 episodes x 13 configs = 3,120 episodes).
data:
  episodes_per_task: 15
  annotated_episodes: 24      # subset with subtask-level instructions (S-OnIS prompts)
  eval_demos_per_task: 4      # one-shot demonstrations for the 8 eval tasks
  render_size: 224
  frame_stride: 1             # keep every n-th rendered frame
  seed: 0
  config_ids: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]   # which train_m configs to build

# Semantic skill sequence encoders (Phi_enc) and semantic skill decoder (Phi_dec).
skills:
  s_onis:                     # Table "Hyperparameters for S-OnIS"
    batch_size: 1024
    prompt_tokens: 16         # prompt theta_p: 16 vectors ...
    prompt_dim: 512           # ... in 512-dim
    clip_frames: 30           # H, frames of a video clip
    contrastive_alpha: 1.0    # alpha in the prompt loss
  u_onis:                     # Table "Hyperparameters for U-OnIS"
    batch_size: 1024
    encoder: causal_transformer   # theta_v, theta_l
    n_layers: 1
    n_heads: 4
    codebook_size: 20         # K codebooks for theta_l
    codebook_dim: 10
    lr: 5.0e-5
    subtraj_len: 20           # H
    contrastive_alpha: 1.0
  decoder:                    # semantic skill decoder Phi_dec (both variants)
    n_layers: 4
    hidden: 128
    activation: leaky_relu
    lr: 1.0e-4
    done_window: 5            # skill-done label on [t-5, t+5] (Appendix B.1)

# Dynamics encoder psi_enc and inverse dynamics decoder psi_dec (both variants).
dynamics_encoder:
  batch_size: 1024
  n_fc_layers: 3              # "3 FC with LSTM"
  recurrent: lstm
  activation: leaky_relu
  codebook_size: 20           # M
  codebook_dim: 10
  lr: 5.55e-4
  subtraj_len: 3              # H0
  decoder:
    n_layers: 5
    hidden: 128
    activation: leaky_relu
    lr: 1.0e-4

# Skill transfer module pi_tr (behaviour cloning).
skill_transfer:
  batch_size: 1024
  n_layers: 5
  hidden: 128
  activation: leaky_relu
  lr: 1.0e-4

baselines:
  bcz:                        # Table "Hyperparameters for BC-Z"
    batch_size: 1024
    n_layers: 5               # language regression network: 5 FC ...
    hidden: 512               # ... with 512 units
    subtraj_len: 10
    lr: 1.0e-4
  dt:                         # Table "Hyperparameters for DT"
    batch_size: 64
    n_layers: 3
    embed_dim: 128
    n_heads: 4
    dropout: 0.1
    lr: 1.0e-4
  spirl:                      # Table "Hyperparameters for SPiRL"
    batch_size: 1024
    encoder_fc_layers: 1      # skill encoder: 1 FC with LSTM
    encoder: lstm
    n_layers: 7               # primitive policy: 7 FC ...
    hidden: 128               # ... with 128 units
    subtraj_len: 10
    skill_dim: 20
    lr: 1.0e-4

# One-shot imitation evaluation (paper Tables 1-2: K = 1, 2, 4 x 4 levels).
evaluation:
  # episodes per (method, modality, K, level) cell; 48 gives a 95% interval of at
  # most +-14.2 points on a success rate (the design's +-15 point target)
  episodes_per_cell: 48
  K: [1, 2, 4]
  levels: [stationary, low, medium, high]
  seed: 1000

profiles:
  # CI: the whole DAG in minutes
  tiny:
    data:
      episodes_per_task: 1
      annotated_episodes: 4
      eval_demos_per_task: 1
      render_size: 64
      frame_stride: 10
      config_ids: [0, 6, 12]
    skills:
      s_onis: {batch_size: 64}
      u_onis: {batch_size: 64}
    dynamics_encoder: {batch_size: 64}
    skill_transfer: {batch_size: 64}
    baselines:
      bcz: {batch_size: 64}
      spirl: {batch_size: 64}
    evaluation:
      episodes_per_cell: 2
  # default: a 2-core laptop, whole `snakemake -j2 all` in about 45 minutes
  quick:
    data:
      episodes_per_task: 2
      annotated_episodes: 24
      render_size: 112
      frame_stride: 5
  # the paper's scale: the base values above
  paper: {}
