"""Checkpoints: the previous one is kept, and a torn last one is named and read around."""

from __future__ import annotations

import logging

import pytest

from morph_rl.checkpoint import (
    CHECKPOINT_KEYS,
    CheckpointError,
    load_checkpoint,
    save_checkpoint,
    saved_genome,
)


def checkpoint(generation: int) -> dict:
    import torch

    state = {"version": 1, "strategy": {}, "state": {"generation": generation}, "rng": {}}
    return {**state, "genomes": {"mean": torch.full((3,), float(generation))}}


def test_each_write_keeps_the_one_before(tmp_path):
    assert set(checkpoint(0)) == set(CHECKPOINT_KEYS)
    for generation in (1, 2, 3):
        save_checkpoint(tmp_path, checkpoint(generation))
    assert load_checkpoint(tmp_path)["state"]["generation"] == 3
    previous = tmp_path / "checkpoints" / "previous.pt"
    last = tmp_path / "checkpoints" / "last.pt"
    assert previous.stat().st_ino != last.stat().st_ino
    assert sorted(p.name for p in last.parent.iterdir()) == ["last.pt", "previous.pt"]


def test_a_torn_last_checkpoint_falls_back_to_the_previous_one_by_name(tmp_path, caplog):
    save_checkpoint(tmp_path, checkpoint(1))
    save_checkpoint(tmp_path, checkpoint(2))
    last = tmp_path / "checkpoints" / "last.pt"
    last.write_bytes(last.read_bytes()[:200])
    with caplog.at_level(logging.WARNING, logger="morph_rl.checkpoint"):
        assert load_checkpoint(tmp_path)["state"]["generation"] == 1
    assert f"checkpoint {last} cannot be read" in caplog.text and "previous.pt" in caplog.text
    assert saved_genome(tmp_path, "mean").tolist() == [1.0, 1.0, 1.0]


def test_unreadable_checkpoints_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="no checkpoint at"):
        load_checkpoint(tmp_path)
    save_checkpoint(tmp_path, checkpoint(1))
    last = tmp_path / "checkpoints" / "last.pt"
    last.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match=f"checkpoint {last} cannot be read"):
        load_checkpoint(tmp_path)  # no previous one yet
    save_checkpoint(tmp_path, {"version": 1})
    with pytest.raises(CheckpointError, match=r"is not a morph_rl checkpoint \(no \['strategy'"):
        load_checkpoint(tmp_path)
