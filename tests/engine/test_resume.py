"""Resume: continuing from last.ckpt gives bit-identical weights, metrics and callback states."""

import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from engine.toys import ToyModule, make_trainer, resume_run, weights_of
from roar_lab.engine import Callback, CheckpointMismatchError


def uninterrupted(root, num_workers=0):
    module, trainer, data = resume_run(root, num_workers=num_workers)
    trainer.fit(module, data)
    return module, trainer


def resumed(root, num_workers=0):
    module, trainer, data = resume_run(root, num_workers=num_workers, resume=True)
    trainer.fit(module, data, ckpt_path="last")
    return module, trainer


def assert_same_run(reference_root, root, reference, run):
    (reference_module, reference_trainer), (module, trainer) = reference, run
    expected, actual = weights_of(reference_module), weights_of(module)
    assert all(torch.equal(expected[key], actual[key]) for key in expected)
    assert trainer.global_step == reference_trainer.global_step
    for name in ("ModelCheckpoint", "EarlyStopping"):
        [left] = [c.state_dict() for c in reference_trainer.callbacks if name in c.state_key]
        [right] = [c.state_dict() for c in trainer.callbacks if name in c.state_key]
        assert left == right
    assert (root / "metrics.jsonl").read_text() == (reference_root / "metrics.jsonl").read_text()
    assert (root / "metrics.csv").read_text() == (reference_root / "metrics.csv").read_text()


@pytest.mark.parametrize("num_workers", [0, 1])
def test_stop_after_an_epoch_and_resume(tmp_path, num_workers):
    reference = uninterrupted(tmp_path / "reference", num_workers)
    module, trainer, data = resume_run(tmp_path / "run", num_workers=num_workers, max_epochs=2)
    trainer.fit(module, data)
    run = resumed(tmp_path / "run", num_workers)
    assert_same_run(tmp_path / "reference", tmp_path / "run", reference, run)


class CrashAt(Callback):
    def __init__(self, epoch, batch):
        self.epoch, self.batch = epoch, batch

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx):
        if (trainer.current_epoch, batch_idx) == (self.epoch, self.batch):
            raise KeyboardInterrupt("crash")


def test_crash_mid_epoch_and_resume(tmp_path):
    reference = uninterrupted(tmp_path / "reference")
    module, trainer, data = resume_run(tmp_path / "run", callbacks=[CrashAt(2, 5)])
    with pytest.raises(KeyboardInterrupt):
        trainer.fit(module, data)
    run = resumed(tmp_path / "run")
    assert_same_run(tmp_path / "reference", tmp_path / "run", reference, run)


def test_killed_process_mid_epoch_and_resume(tmp_path):
    job = Path(__file__).with_name("resume_job.py")
    killed = subprocess.run([sys.executable, str(job), str(tmp_path / "run"), "2", "3"],
                            capture_output=True, text=True, timeout=120)
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    assert torch.load(tmp_path / "run" / "checkpoints" / "last.ckpt", weights_only=True)["epoch"] == 2
    reference = uninterrupted(tmp_path / "reference")
    run = resumed(tmp_path / "run")
    assert_same_run(tmp_path / "reference", tmp_path / "run", reference, run)


def test_resuming_a_finished_run_trains_no_further(tmp_path):
    reference = uninterrupted(tmp_path / "run")
    module, trainer = resumed(tmp_path / "run")
    assert trainer.current_epoch == 4 and trainer.global_step == reference[1].global_step
    expected = weights_of(reference[0])
    assert all(torch.equal(expected[k], v) for k, v in weights_of(module).items())


def test_resume_without_a_checkpoint_starts_afresh(tmp_path):
    module, trainer, data = resume_run(tmp_path, resume=True, max_epochs=1)
    with pytest.warns(UserWarning, match="does not exist: training from the start"):
        trainer.fit(module, data, ckpt_path="last")
    assert trainer.current_epoch == 1


def test_resume_into_another_configuration_is_an_error(tmp_path):
    module, trainer, data = resume_run(tmp_path, max_epochs=1)
    trainer.fit(module, data)
    other = ToyModule(hidden=8, dropout=0.5)
    with pytest.raises(CheckpointMismatchError, match="hparam dropout: checkpoint 0.3, model 0.5"):
        make_trainer(tmp_path).fit(other, data, ckpt_path="last")
