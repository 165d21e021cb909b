"""Files the package writes and reads: atomic writes that survive kills and full disks
(:mod:`.atomic`), output folders that are ours, locked and free of symlinks out
(:mod:`.outdir`), and bounded readers of YAML, JSON and ``.npz`` that refuse what a crafted
or torn file holds (:mod:`.readers`). docs/reliability.md lists the guarantees."""

from swm_gym.files.atomic import (
    DiskFullError,
    atomic_write,
    save_figure,
    use_file_backend,
    write_json,
    write_text,
)
from swm_gym.files.outdir import OutDir, claim_out_dir
from swm_gym.files.readers import load_json, load_npz, load_yaml, parse_yaml

__all__ = [
    "DiskFullError",
    "OutDir",
    "atomic_write",
    "claim_out_dir",
    "load_json",
    "load_npz",
    "load_yaml",
    "parse_yaml",
    "save_figure",
    "use_file_backend",
    "write_json",
    "write_text",
]
