# onis parameters: every hyperparameter of the pipeline lives here.
#
# The base sections below are the *paper* values (Appendix A/B of the OnIS paper).
# A profile (`profiles.<name>`) is a nested override of the base: dicts merge key by
# key, lists and scalars replace.  The active profile is, in order of precedence:
#   `onis ... --profile NAME`  >  env ONIS_PROFILE  >  the `profile` key below;
# for Snakemake: `snakemake ... --config profile=NAME` (the rules pass it to `onis`).
# Every key is validated by onis/config.py (unknown keys, types, ranges, choices).
profile: quick
# torch device of every stage: auto (CUDA where torch sees a GPU, else the CPU) | cpu | cuda.
# An execution setting like --threads (onis/utils/device.py): no stage's params hash reads it.
device: auto

# Multi-stage Meta-world scene (read by onis.envs / onis.data).
env:
  subtasks: [slide puck, close drawer, push button, open door]
  max_steps_per_subtask: 150
  w_scale: 0.8          # units of w_t in the action space (onis/envs/dynamics.py): at the paper's 1.0 the expert that
                        # compensates w_t completes 81% of K = 4 medium episodes, at 0.8 100% of every level's (quick,
                        # 16 per cell; results/experiments/w_scale.json, docs/experiments.md "env.w_scale and the levels")
  jitter: 0.02          # per-episode object position jitter (m)
  camera: scene
  # scene: standard     # absent = standard (4 slots, the 24 orders); long_horizon: the 10-object scene of
                        # tbl: long_horizon, which the variant long_horizon sets (onis/variants.py)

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
  val_demos_per_task: 2       # ours: VALIDATION demonstrations of the 16 train tasks (model selection only)
  render_size: 224
  frame_stride: 1             # keep every n-th rendered frame
  seed: 0
  config_ids: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]   # which train_m configs to build
  expert_noise: 0.2           # ours (DART): std of the noise added to the EXECUTED arm action of the train
                              # episodes; the recorded label stays the clean expert action (onis/data/generate.py);
                              # the paper: none.  The expert still completes 97.5% of the subtasks (90.4% of the
                              # episodes) of the quick train episodes with it (results/experiments/dart_expert_noise.json).
  expert_noise_rho: 0.95      # ours: AR(1) coefficient of that noise per step (0: white; near 1: a drifting bias).
                              # Chosen without the eval dynamics (quick, commit cc45c45, 2026-12-17;
                              # experiments/collection_noise.py -> results/experiments/collection_noise.json;
                              # docs/experiments.md "Collection noise that teaches the unseen dynamics"): trained
                              # on |m| <= 0.2, pi_tr with true skills at the held-out |m| = 0.3 completes K1 / K4
                              # 1.00 / 0.94 with (0.2, 0.95) vs 0.81 / 0.76 with (0.1, 0.9) and 0.63 / 0.23 with
                              # white noise 0.1 (the arm filters white noise out).

# CLIP backbones and frame embeddings (onis/clip; docs/method.md "CLIP backbones").
clip:
  backbone: auto              # auto: openai where its weights can be had, else domain | openai | domain | random
  openai_model: ViT-B-32      # the paper's CLIP (QuickGELU, OpenAI weights)
  openai_hf_hub: timm/vit_base_patch32_clip_224.openai
  # openai_path: /path/to/ViT-B-32.pt   # optional: local checkpoint file or folder
  precision: auto             # image tower on CPU: auto (bf16 for openai where the CPU has native bf16) | fp32 | bf16
  embed_batch: 256
  domain:                     # the in-pipeline backbone (onis/clip/domain.py): corpus + model + training
    clips_per_subtask: 200    # single-subtask clips per subtask, own seeds (never OnIS episodes)
    heldout_fraction: 0.2     # clips held out for the zero-shot retrieval metric
    max_prefix: 3             # other subtasks run (unrendered) before the clip's subtask
    frame_stride: 5           # render every n-th step of a clip (same camera and size as the datasets)
    seed: 0
    vision_arch: resnet       # resnet (open_clip ModifiedResNet) | vit; a conv stem learns far faster from scratch on CPU
    image_size: 96            # frames are resized to this
    patch_size: 16            # vit only
    vision_width: 64          # resnet: stem width; vit: transformer width
    vision_layers: 2          # resnet: bottlenecks per stage; vit: blocks
    text_width: 256
    text_layers: 4
    embed_dim: 256
    epochs: 20
    batch_size: 256
    lr: 1.0e-3
    weight_decay: 0.1
    warmup_steps: 50

# Semantic skill sequence encoders (Phi_enc) and semantic skill decoder (Phi_dec).
skills:
  seed: 0                     # ours: base seed of the skills stages (derived per stage)
  s_onis:                     # Table "Hyperparameters for S-OnIS"
    batch_size: 1024
    prompt_tokens: 16         # prompt theta_p: 16 vectors ...
    prompt_dim: 512           # ... in 512-dim (the text width of ViT-B-32; other backbones: their width)
    clip_frames: 30           # H, frames of a video clip (steps t .. t+H-1)
    contrastive_alpha: 1.0    # alpha in the prompt loss
    # not in the paper (ours):
    lr: 2.0e-3                # Adam; CoOp's rate (the paper gives none for theta_p)
    steps: 2000
    label_at: middle          # the step a window v_{t:t+H} shows, in the prompt pairs AND the labels: start = l_t (the paper; labels then run ~H/2 steps ahead: 8.4% of quick steps wrong, 94% of them the next subtask) | middle (3.6% wrong when chosen, commit 0f3a7c9; 5.95% on the quick artifacts of 8592ac3, pi_tr validation 0.98 vs 1.0 with the true labels: results/experiments/true_skill_labels.json)
    sequence: segment         # skill sequence of a video: segment (each subtask one run) | sticky | argmax (onis/skills/sequence.py)
    switch_penalty: 0.05      # cosine units per skill switch (segment, sticky)
    # label_in_order: false    # optional, ours: the train labels take their skills' ORDER from the episode's instruction and decode only where each begins (absent: false, labels from the video alone, the paper; the variant long_horizon sets it)
    # label_boundaries: video  # optional, ours: where the train labels' skills begin, decoded from the video (video, absent: the paper) or where the environment's per-subtask reward fired (reward; the variant long_horizon sets it: docs/experiments.md)
    # annotations: 24          # optional: loss:prompt reads the first n annotated episodes (absent: all data.annotated_episodes; fig:prompt_sample_efficiency's variants set 4 / 8 / 16)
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
    # not in the paper (ours):
    d_model: 64               # transformer width
    video_tokens: 8           # Phi_V(v_{0:T'}) as 8 ordered chunk embeddings
    bc_layers: 3              # action reconstruction f(s_t, z_l): 3 FC ...
    bc_hidden: 128            # ... with 128 units
    vq_beta: 0.25             # commitment weight (VQ-VAE's)
    negatives: 0              # loss:unsup negatives per row: 0 = every other instruction of L (the paper); k = k drawn
    steps: 20000
    # ours, optional (absent: the paper as written, which completes 8-25% at K = 1 here; chosen on the VALIDATION
    # split, experiments/u_onis_deployment.py, results/experiments/u_onis_deployment.json, docs/method.md):
    language_context: clauses # theta_l's Phi_L(l) as its clauses' embeddings in order (absent / sentence: ONE
                              # embedding of the whole instruction, which cannot tell the orders apart:
                              # results/experiments/instruction_embeddings.json)
    prefixes: true            # train also on the k-subtask prefixes of the episodes, cut where the per-subtask
                              # reward says subtask k was done, with the first k clauses (onis/data/prefixes.py)
    hold: reward              # a code holds until the next per-subtask reward in training and labelling, and while
                              # Phi_dec says its skill goes on in deployment (absent / step: re-inferred each step;
                              # horizon: every H steps, LISA's options)
  decoder:                    # semantic skill decoder Phi_dec (both variants)
    n_layers: 4
    hidden: 128
    activation: leaky_relu
    lr: 1.0e-4
    done_window: 5            # skill-done label on [t-5, t+5] (Appendix B.1)
    batch_size: 1024          # ours (the paper's batch size of the other modules)
    steps: 20000              # ours
  selection:                  # ours: S-OnIS video decoding candidates, scored on the VALIDATION demos of the
    sequence: [segment, sticky, argmax]           # train tasks (eval_skills; never the eval demos); the
    switch_penalty: [0.0, 0.02, 0.05, 0.1, 0.2]   # table "Model selection" shows whether s_onis.{sequence, switch_penalty} is the best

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
  # not in the paper (ours):
  hidden: 128                 # width of the FC layers and the LSTM
  input_dims: 4               # psi_enc reads the first 4 state dims (hand xyz, gripper) + actions
  pair_strategy: episode      # positive pairs: fixed (Fixed+-N) | random (Random+-N) | episode (Random+-T, paper default)
  pair_n: 10                  # N of Fixed+-N / Random+-N
  contrastive_alpha: 1.0      # temperature of equ:L_CON
  # ablation switches (Table tbl: ablation_contrastive)
  contrastive: true
  # ours: h continuous (the paper quantizes it, "w/ VQ"): chosen on the held-out dynamics of the TRAIN
  # tasks (experiments/averaging_vs_continuous_h.py -> results/experiments/averaging_vs_continuous_h.json;
  # quick, commit 83cc0a5, 2026-12-18; docs/experiments.md "Averaging does not extrapolate; a continuous h
  # does"): pi_tr trained on |m| <= 0.2 completes 0.93-0.99 of K = 4 at the held-out |m| = 0.3 without
  # VQ, 0.64-0.85 with it; 0.94-0.98 without VQ on the artifacts of 8592ac3
  vq: false
  recon: true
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
  # not in the paper (ours):
  steps: 20000                # Algorithm 1 iterations (joint with psi_enc, psi_dec)
  seed: 0
  ema: 0.999                  # exponential moving average of the weights (0: off); the EMA is the deployed model
  selection:                  # keep the weights with the best closed-loop score on the VALIDATION split
    every: 1000               #   (train tasks, own seeds, training dynamics; pi_tr with the true skills); 0: off
    episodes: 16              #   validation episodes per K
    K: [1, 4]
  dynamics_embedding: true    # pi_tr reads the dynamics embedding h (false: "OnIS wo/h", fig:tsne-feat-appendix)

baselines:
  seed: 0                     # ours: base seed of the baseline stages (derived per stage)
  # the same step policy as skill_transfer (a fair comparison), ours:
  ema: 0.999                  # exponential moving average of the weights; the EMA is the deployed model
  selection:                  # keep the weights with the best closed-loop score on the VALIDATION split (train
    every: 1000               #   tasks, own seeds, training dynamics; the baseline's own policy given the
    episodes: 16              #   instruction or a val_demos video of the task); 0: off
    K: [1, 4]
    converge_delta: 0.03      # ours: stop once two consecutive validation scores differ by less (0: run all the steps)
    min_steps: 5000           #   ... not before this many updates (quick: BC-Z 0.70 / 0.70 at 3k / 4k, then 0.76 at 6k)
  prefixes: true              # ours (absent: false): train also on the k-subtask prefixes of the episodes (cut where the
                              # per-subtask reward says subtask k was done, the first k clauses, the video up to the
                              # cut), the augmentation skills.u_onis.prefixes gives U-OnIS (onis/data/prefixes.py)
  video_tokens: 1             # ours: the video context as this many ordered chunk means (1: the mean of all frames)
  video_pairing: task         # ours: a training sample's video: episode (its own) | task (a random train episode of
                              # the same task and prefix, as a demonstration is at evaluation)
  context_norm: true          # ours: DT and SPiRL standardise the CLIP embedding they concatenate to the state, per
                              # dimension by the train contexts (a unit embedding's components are ~10x smaller than the
                              # standardised state's; V-SPiRL's validation 0.37 -> 0.73, docs/experiments.md)
  bcz:                        # Table "Hyperparameters for BC-Z"
    batch_size: 1024
    n_layers: 5               # language regression network: 5 FC ...
    hidden: 512               # ... with 512 units
    subtraj_len: 10           # history of 10 state-action pairs
    lr: 1.0e-4
    # not in the paper (ours):
    policy_layers: 5          # BC policy MLP
    policy_hidden: 256
    action_history_dropout: 0.0   # >0: zero the past actions of a training sample w.p. p (against copying the last action)
    conditioning: film        # how the policy reads the task embedding: concat (appended to its input) | film (BC-Z's FiLM)
    steps: 20000
  dt:                         # Table "Hyperparameters for DT" (V-DT, L-DT and Multi-DT)
    batch_size: 64
    n_layers: 3
    embed_dim: 128
    n_heads: 4
    dropout: 0.1
    lr: 1.0e-4
    # not in the paper (ours):
    context_len: 20           # steps per sequence (3 tokens each)
    return_bins: 13           # Multi-DT return tokens: R in {0, 1/12, ..., 1} (exact for K = 1, 2, 3, 4)
    expert_kappa: 10.0        # Multi-DT expert-return conditioning P(R) exp(kappa R) (Multi-game DT's kappa)
    steps: 20000
    weight_decay: 1.0e-4      # > 0: AdamW (the reference DT's 1e-4)
    warmup_steps: 2000        # linear lr warm-up (the reference DT: 10k of 100k updates; here 10% of the steps)
    grad_clip: 0.25           # > 0: clip the gradient norm (the reference DT's 0.25)
    precision: fp32           # the training forward pass: auto | fp32 | bf16 (autocast; auto = bf16 where the
                              #   device computes it natively, else fp32; quick: auto, docs/method.md)
  spirl:                      # Table "Hyperparameters for SPiRL"
    batch_size: 1024
    encoder_fc_layers: 1      # skill encoder: 1 FC with LSTM
    encoder: lstm
    n_layers: 7               # primitive policy: 7 FC ...
    hidden: 128               # ... with 128 units
    subtraj_len: 10
    skill_dim: 20
    lr: 1.0e-4
    # not in the paper (ours):
    prior_layers: 5           # learned skill prior p(z | s, c): 5 FC ...
    prior_hidden: 128         # ... with 128 units
    beta: 5.0e-4              # weight of KL(q || N(0, I)) (SPiRL's)
    steps: 20000

# One-shot imitation evaluation (paper Tables 1-2: K = 1, 2, 4 x 4 levels).
evaluation:
  # episodes per (method, modality, K, level) cell; 48 gives a 95% interval of at
  # most +-14.2 points on a success rate (the design's +-15 point target)
  episodes_per_cell: 48
  K: [1, 2, 4]
  levels: [stationary, low, medium, high]
  seed: 1000
  # not in the paper (ours):
  tasks: 8                    # the first n of the 8 eval tasks (onis.envs.EVAL_TASK_IDS)
  batch: 48                   # environments stepped in lockstep (batched policy inference; one K, mixed tasks)
  decoder_threshold: 0.3      # Phi_dec output above which a skill is done (Alg. 2) ...
  decoder_hold: 12            # ... for this many consecutive steps (1 = the rising edge, Alg. 2 literally; ours:
                              # Phi_dec rises ~10 steps before the subtask is done, its labels being +-5 steps
                              # wide and the skill labels jittered; chosen on the VALIDATION split,
                              # experiments/decoder_switching.py, quick, commit cc45c45: K = 4 score 0.51 at (0.5, 1)
                              # -> 0.77 at (0.3, 12); on the artifacts of 8592ac3 0.27 -> 0.875, and 0.92 at (0.2, 14):
                              # results/experiments/decoder_switching.json)
  min_skill_steps: 10         # a skill runs at least this many steps before a switch
  unseen_m: [-0.6, 0.0]       # table:language_stationary: m ~ U[lo, hi], b = 0 (paper: m from -0.6 to 0)
  # table:novellanguage: the eval instructions rephrased by a held-out variant (onis.data.instructions;
  # none | verb_replacement | modifier_extension | verbose_instruction); the main run uses none
  instruction_variant: none
  u_onis_codes: held          # ours: U-OnIS's code held while Phi_dec says its skill goes on, switched as S-OnIS's
                              # (held; needed by skills.u_onis.hold: reward) or re-inferred at every step (online,
                              # absent: Algorithm 2 as written)

# fig:dynamics_robustness (an ablation): the eval tasks in stationary dynamics, evaluation.K x
# evaluation.episodes_per_cell episodes per K, for S-OnIS, U-OnIS and every language baseline.
robustness:
  m: [-0.6, 0.6]              # m ~ U[lo, hi], b = 0 (paper: |m| up to 0.6) ...
  bins: [0.0, 0.15, 0.3, 0.45, 0.6]   # ... binned by |m| in the report (edges; the trained range ends at 0.3)

# noisyvisual (Appendix "Use Case Experiment Details"): the eval video demonstrations' frames
# corrupted before CLIP sees them (onis.clip.noise, torchvision transforms v2); every frame
# draws its own noise.  The main run uses none; the noisy_* variants (onis/variants.py) set kind.
video_noise:
  kind: none                  # none | color_jitter | gaussian_noise | cutout | combined (the three, in this order)
  seed: 77
  brightness: 0.1             # color jitter: factors ~ U[1 - x, 1 + x] ...
  contrast: 0.1
  saturation: 0.1
  hue: 0.025                  # ... and a hue shift ~ U[-x, x]
  gaussian_mean: 1.0          # Gaussian noise on 0-255 pixels: mean 1, variance ~ U[1, 10] per frame
  gaussian_variance: [1.0, 10.0]
  cutout_squares: 16          # cutout: 16 squares of 4 x 4 px at a 224 px frame (the side scales
  cutout_size: 4              # with the render size, at least 1 px), set to 0
  cutout_at: 224

# tbl: realworld_noisy_finetune, as a stand-in (this project has no real-world videos): the eval
# video demonstrations re-rendered in another visual domain -- the camera moved and tilted, the
# lights dimmed, every colour's hue and saturation changed (onis.envs.visual_shift; the replay of
# the recorded actions reproduces the recorded states, checked) -- then corrupted as video_noise
# says; "w/ fine-tune": theta_p tuned from the trained prompt on ONE annotated demonstration
# rendered in that domain (onis.skills.finetune, `onis finetune-prompt`).  All ours: the paper
# recorded real videos.  The main run: kind none; the shift_* variants (onis/variants.py) set it.
domain_shift:
  kind: none                  # none | shifted
  camera_offset: [0.08, -0.06, 0.05]
  camera_tilt: 4.0
  light_scale: 0.6
  hue_shift: 0.08
  saturation_scale: 0.7
  finetune_episodes: 1        # the paper: a single real-world demonstration with subtask instructions
  finetune_steps: 200          # chosen on VALIDATION (quick; the train tasks' val demos, shifted): S-OnIS skill accuracy
                              # 0.28 / 0.40 / 0.36 / 0.36 / 0.36 after 0 / 200 / 500 / 1000 / 2000 steps (commit a8d7649;
                              # experiments/finetune_steps.py); on the artifacts of 8592ac3 0.57 / 0.45 / 0.38 / 0.38 / 0.38,
                              # no gain (results/experiments/finetune_steps.json, docs/experiments.md)
  finetune_lr: 2.0e-3         # S-OnIS's prompt rate (skills.s_onis.lr)

# table:novellanguage (ours): the offline `domain` text tower knows only its caption grammar's words, so a
# held-out rephrasing ("shut", "press", colours) reaches it as untrained tokens.  wordllama: each word the
# backbone's vocabulary lacks -> the vocabulary word nearest in WordLlama's pretrained space (it ships in its
# wheel), if their cosine >= threshold, else dropped (onis.clip.word_knowledge; threshold set a priori).
# Read by the language evaluations only; a backbone with an open vocabulary (openai) is left alone.
word_knowledge:
  kind: none                  # none (the paper: CLIP's own vocabulary) | wordllama
  threshold: 0.3

profiles:
  # CI: the whole DAG in minutes
  tiny:
    data:
      episodes_per_task: 1
      annotated_episodes: 4
      eval_demos_per_task: 1
      val_demos_per_task: 1
      render_size: 64
      frame_stride: 10
      config_ids: [0, 6, 12]
    clip:
      domain: {clips_per_subtask: 8, frame_stride: 10, image_size: 64, vision_width: 16, vision_layers: 1,
               text_width: 64, text_layers: 1, embed_dim: 64, epochs: 4, batch_size: 64, lr: 3.0e-3, warmup_steps: 5}
    skills:
      s_onis: {batch_size: 64, steps: 40}
      u_onis: {batch_size: 64, steps: 40, negatives: 4}
      decoder: {batch_size: 64, steps: 100}
    dynamics_encoder: {batch_size: 64}
    skill_transfer: {batch_size: 64, steps: 60, selection: {every: 30, episodes: 2, K: [1]}}
    baselines:
      selection: {every: 30, episodes: 2, K: [1]}
      bcz: {batch_size: 64, steps: 30}
      dt: {batch_size: 16, steps: 30, context_len: 8, warmup_steps: 3}
      spirl: {batch_size: 64, steps: 30}
    evaluation:
      episodes_per_cell: 2
      tasks: 2
      K: [1, 2]
      levels: [stationary, high]
  # default: a 2-core laptop, whole `snakemake -j2 all` in about 1.5 hours (data 9 min, CLIP + skills + transfer + OnIS evaluation ~40 min, baselines ~30 min; measured on a loaded machine)
  quick:
    data:
      episodes_per_task: 2
      annotated_episodes: 24
      render_size: 112
      frame_stride: 5
    skills:
      s_onis: {steps: 300}
      u_onis: {batch_size: 128, steps: 3000, negatives: 4, d_model: 32, lr: 1.0e-3}   # fewer steps: larger lr (paper 5e-5)
      decoder: {steps: 2000}
    # fewer steps than the paper's scale: larger learning rates for pi_tr / psi_dec (paper 1e-4)
    skill_transfer: {batch_size: 512, steps: 2500, lr: 1.0e-3}
    dynamics_encoder: {decoder: {lr: 1.0e-3}}
    evaluation: {episodes_per_cell: 48}   # Tables 1/2: 48 episodes per (K, level) cell, so a K = 1 cell can separate 90 from 75
    # per-method budgets by the validation curve: at pi_tr's 2,500 updates the baselines'
    # validation success was still rising (BC-Z 0.33 / 0.34 / 0.41 at 1k / 2k / 2.5k, L-DT 0.12 / 0.22
    # at 1k / 2k); the rollout selection keeps the best checkpoint of the longer run.  Measured (1
    # thread, idle): BC-Z 24 steps/s, SPiRL 15 steps/s, DT 5.5 steps/s at these batch sizes.
    baselines:
      bcz: {batch_size: 256, steps: 10000, lr: 3.0e-4}
      # DT: up to 10k updates, as its curve asks (L-DT 0.55 at 6k, converged at 8k); the forward pass in bfloat16
      # where the CPU computes it natively (AVX-512 BF16 / AMX: 1.39x the step, the same validation curve to 5k:
      # 0.08 0.25 0.35 0.27 0.34 against fp32's 0.07 0.24 0.40 0.28 0.34), fp32 elsewhere (bf16 emulated on an
      # AVX2-only CPU: ~10x slower a step)
      dt: {steps: 10000, lr: 3.0e-4, context_len: 10, warmup_steps: 500, precision: auto}
      spirl: {batch_size: 256, steps: 10000, lr: 3.0e-4}
    clip:
      # width 16 is ~3x cheaper a step than 32 and learns as well; lr 3e-3 stalled (45% held-out), 1e-3 learns;
      # every 5th step rendered (2x frames of the same rollouts for ~+20 s of corpus)
      domain: {clips_per_subtask: 40, frame_stride: 5, image_size: 64, vision_width: 16, vision_layers: 1,
               text_width: 128, text_layers: 2, embed_dim: 128, epochs: 20, batch_size: 64, lr: 1.0e-3, warmup_steps: 20}
  # the paper's scale: the base values above
  paper: {}
