"""Reference numbers from the OnIS paper (ICML 2023), shown only in columns labelled
"paper".  Section A.2: 16 train tasks x 15 episodes x 13 dynamics configs = 3,120."""

from onis.constants import LEVELS

PAPER_DATASET = {
    "train_tasks": 16,
    "episodes_per_task": 15,
    "configs": 13,
    "episodes_per_config": 16 * 15,
    "episodes_total": 16 * 15 * 13,
    "annotated_episodes": 24,  # Section 5: "we annotate 24 episodes (0.76% of our dataset)"
    "train_m": [-0.3, -0.25, -0.2, -0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3],
}

# Tables `main:visual` (video demonstration) and `main:language` (language instruction):
# success rates in %, per (K, level), per method.

def _table(cols: tuple[str, ...], rows: dict[int, list[list[float]]]) -> dict:
    return {(K, lv): dict(zip(cols, vals)) for K, block in rows.items() for lv, vals in zip(LEVELS, block)}


PAPER_VIDEO = _table(("V-SPiRL", "BC-Z", "U-OnIS", "S-OnIS"), {
    1: [[61.48, 75.00, 95.80, 100.0], [48.23, 48.33, 86.28, 94.55], [45.22, 44.29, 84.09, 94.34],
        [39.09, 37.63, 81.10, 90.49]],
    2: [[61.75, 71.08, 67.50, 100.0], [41.66, 42.85, 75.75, 85.66], [43.39, 47.61, 73.07, 84.29],
        [30.33, 22.09, 66.00, 81.62]],
    4: [[47.44, 21.01, 64.38, 91.67], [27.31, 14.38, 50.03, 74.95], [20.82, 12.79, 49.22, 74.89],
        [15.54, 11.13, 49.82, 70.19]],
})
PAPER_LANGUAGE = _table(("L-DT", "L-SPiRL", "BC-Z", "U-OnIS", "S-OnIS"), {
    1: [[92.66, 100.0, 100.0, 87.70, 100.0], [62.49, 54.29, 96.61, 90.40, 95.00],
        [53.84, 50.71, 75.32, 81.29, 89.04], [20.19, 47.75, 68.91, 82.19, 88.50]],
    2: [[58.33, 60.08, 76.25, 74.50, 95.00], [47.12, 29.35, 45.27, 60.44, 83.17],
        [33.17, 34.34, 35.00, 69.24, 78.50], [30.28, 20.51, 25.52, 66.67, 77.27]],
    4: [[37.73, 43.16, 40.30, 67.71, 87.50], [22.11, 22.83, 20.23, 59.64, 76.60],
        [20.43, 15.50, 20.60, 56.68, 71.39], [8.90, 16.39, 11.13, 54.82, 66.92]],
})
PAPER_ONESHOT = {"video": PAPER_VIDEO, "language": PAPER_LANGUAGE}

# Table `tbl:multi_dt` (App. "Additional Baseline: Multigame-DT"): language instructions,
# the Table 2 cells with Multi-DT beside L-DT, BC-Z, U-OnIS, S-OnIS.
_MULTI_DT = {1: [100.0, 85.58, 73.07, 66.34], 2: [68.75, 53.84, 52.40, 42.79], 4: [31.25, 20.55, 18.51, 14.90]}
PAPER_MULTI_DT = {(K, lv): {"Multi-DT": _MULTI_DT[K][i], **{m: PAPER_LANGUAGE[(K, lv)][m]
                                                          for m in ("L-DT", "BC-Z", "U-OnIS", "S-OnIS")}}
                  for K in _MULTI_DT for i, lv in enumerate(LEVELS)}

# Table `table:language_stationary` (App. "Additional Experiments for Unseen Environments"):
# language instructions, unseen stationary dynamics (m from -0.6 to 0, b = 0), per K.
PAPER_LANGUAGE_STATIONARY = {K: dict(zip(("L-DT", "L-SPiRL", "BC-Z", "U-OnIS", "S-OnIS"), vals)) for K, vals in {
    1: [57.81, 29.68, 78.13, 70.32, 94.79],
    2: [33.59, 37.50, 26.57, 66.57, 77.04],
    4: [21.09, 17.96, 18.60, 47.44, 60.58],
}.items()}

# Table `table:temporal_contrastive` (Sec. 5.3, "Effect by temporal contrast"): positive-pair
# sampling of the dynamics encoder; rows "Unseen Stationary" and "Non-Stationary".
PAPER_TEMPORAL_CONTRASTIVE = {row: dict(zip(("Fixed±1", "Fixed±10", "Random±10", "Random±T"), vals)) for row, vals in {
    "Unseen Stationary": [49.50, 54.25, 55.00, 63.25],
    "Non-Stationary": [39.75, 44.50, 63.25, 62.50],
}.items()}

# Table `tbl: ablation_contrastive` (App. "Ablation Studies"): the dynamics encoder's losses,
# per (K, level); the paper has no "OnIS wo/h" column (that model appears in fig:tsne-feat-appendix).
PAPER_ABLATION_CONTRASTIVE = _table(
    ("w/ Contra, w/ VQ", "w/ Contra, wo/ VQ", "wo/ Contra, w/ VQ", "wo/ Contra, wo/ VQ", "wo/ Recon"), {
        1: [[100.0, 100.0, 100.0, 100.0, 100.0], [95.01, 93.84, 92.30, 89.42, 89.10],
            [94.55, 92.11, 83.65, 77.24, 84.40], [88.50, 89.42, 72.62, 61.21, 81.76]],
        2: [[100.0, 100.0, 68.75, 79.16, 95.10], [85.82, 83.75, 66.98, 76.60, 75.04],
            [84.42, 82.37, 61.37, 58.52, 74.45], [81.14, 69.07, 49.34, 48.96, 75.04]],
        4: [[87.50, 88.09, 46.88, 58.34, 85.50], [80.11, 74.45, 45.97, 53.50, 71.96],
            [75.24, 75.58, 43.50, 44.31, 67.04], [66.92, 63.19, 34.39, 34.13, 65.32]],
    })

# Table `noisyvisual` (Sec. 5.4 "Use Cases"): 4-stage tasks from corrupted video demonstrations.
# The "No noise" row is ours: Table 1's K = 4 cells averaged over the four levels.
PAPER_NOISYVISUAL = {row: dict(zip(("V-SPiRL", "BC-Z", "U-OnIS", "S-OnIS"), vals)) for row, vals in {
    "Color jitter": [0.00, 2.78, 35.19, 68.05],
    "Gaussian noise": [0.00, 0.00, 25.42, 20.83],
    "Cutout": [0.00, 0.00, 27.78, 8.33],
}.items()}
PAPER_NOISYVISUAL["No noise"] = {m: round(sum(PAPER_VIDEO[(4, lv)][m] for lv in LEVELS) / len(LEVELS), 2)
                                 for m in ("V-SPiRL", "BC-Z", "U-OnIS", "S-OnIS")}

# Table `tbl: realworld_noisy_finetune` (App. "Real-world video demonstration"): real-world videos at
# three noise levels, S-OnIS without and with the prompt fine-tuned on one real demonstration.  Our
# stand-in's rows are these columns (a shifted render domain, not real videos): wo/ noise, noisy, very noisy.
_RW_ROWS = ("Shifted", "Shifted, noisy", "Shifted, very noisy")
PAPER_REALWORLD = {row: {"S-OnIS": a, "S-OnIS w/ fine-tune": b} for row, a, b in zip(
    _RW_ROWS, (91.67, 73.75, 54.38), (91.67, 83.13, 67.50))}
PAPER_REALWORLD_MATCH = {row: {"S-OnIS": a, "S-OnIS w/ fine-tune": b} for row, a, b in zip(
    _RW_ROWS, (100.0, 72.08, 52.92), (100.0, 89.16, 76.46))}

# Table `table:novellanguage` (Sec. 5.4, "Instruction variation"): unseen rephrasings of the instructions.
PAPER_NOVELLANGUAGE = {row: dict(zip(("U-OnIS", "S-OnIS"), vals)) for row, vals in {
    "Seen instruction": [70.01, 93.50],
    "Verb replacement": [70.01, 93.50],
    "Modifier extension": [70.01, 93.50],
    "Verbose instruction": [40.74, 54.25],
}.items()}

# tbl: long_horizon: OnIS on the 10-object tasks, success rate (%) per K = 1..10, per modality
PAPER_LONG_HORIZON = {
    "language": dict(zip(range(1, 11), (99.33, 76.0, 74.66, 69.33, 65.33, 58.0, 50.66, 44.0, 36.0, 26.0))),
    "video": dict(zip(range(1, 11), (99.33, 72.0, 64.0, 60.33, 42.0, 29.0, 10.03, 4.0, 1.33, 0.0))),
}
