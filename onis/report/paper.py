"""Reference numbers from the OnIS paper (ICML 2023), shown only in columns labelled
"paper".  Section A.2: 16 train tasks x 15 episodes x 13 dynamics configs = 3,120."""

PAPER_DATASET = {
    "train_tasks": 16,
    "episodes_per_task": 15,
    "configs": 13,
    "episodes_per_config": 16 * 15,
    "episodes_total": 16 * 15 * 13,
    "annotated_episodes": 24,  # Section 5: "we annotate 24 episodes (0.76% of our dataset)"
    "train_m": [-0.3, -0.25, -0.2, -0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3],
}
