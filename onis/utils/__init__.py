"""Small shared helpers: atomic file writes, seeding, git/commit info."""

from onis.utils.io import (atomic_path, atomic_write_bytes, atomic_write_json, atomic_write_text,
                           atomic_write_yaml)
from onis.utils.seeding import derive_seed, make_rng, seed_everything
from onis.utils.gitinfo import git_commit, git_info

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_json", "atomic_write_text",
           "atomic_write_yaml", "derive_seed", "make_rng", "seed_everything", "git_commit", "git_info"]
