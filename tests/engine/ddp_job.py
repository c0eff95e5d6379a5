"""The DDP test's job: under torchrun, fit the toy model, then evaluate it unsharded and sharded.

Usage: torchrun --nproc_per_node 2 ddp_job.py OUT PER_RANK_BATCH
Writes OUT/rank<r>.json (metrics) on every rank and OUT/weights.pt on rank 0.
"""

import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))

from toys import DDP_RUN, ToyData, make_module, make_trainer, weights_of  # noqa: E402


def main(out: Path, batch_size: int) -> None:
    module = make_module()
    data = ToyData(batch_size=batch_size, **DDP_RUN["data"])
    trainer = make_trainer(out / "run", **DDP_RUN["trainer"])
    trainer.fit(module, data)
    results = {"fit": trainer.callback_metrics, "test": trainer.test(module, data),
               "val": trainer.validate(module, data)}
    module.sharded_evaluation = True
    results["sharded_val"] = trainer.validate(module, data)
    (out / f"rank{trainer.global_rank}.json").write_text(json.dumps(results))
    if trainer.is_global_zero:
        torch.save(weights_of(module), out / "weights.pt")


if __name__ == "__main__":
    main(Path(sys.argv[1]), int(sys.argv[2]))
