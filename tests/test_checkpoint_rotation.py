"""A checkpoint this process wrote is rotated without unpickling it again; any other is checked in full."""

import numpy as np
import pytest
import torch

from tame_warp import runs


def count_loads(monkeypatch) -> list[str]:
    loads: list[str] = []
    real = torch.load

    def counting(f, *args, **kwargs):
        loads.append(str(f))
        return real(f, *args, **kwargs)

    monkeypatch.setattr(torch, "load", counting)
    return loads


def test_own_checkpoint_rotates_without_a_reload(tmp_path, monkeypatch):
    state = {"next_generation": 1, "x": np.arange(100.0)}
    runs.save_checkpoint(tmp_path, state)
    loads = count_loads(monkeypatch)
    runs.save_checkpoint(tmp_path, dict(state, next_generation=2))
    assert loads == []  # the bytes it wrote are still there: rotated unread
    assert runs.load_checkpoint(tmp_path)["next_generation"] == 2
    (tmp_path / runs.CHECKPOINT).write_bytes(b"")  # the rotated one is the first, intact
    assert runs.load_checkpoint(tmp_path, warn=lambda m: None)["next_generation"] == 1


@pytest.mark.parametrize("change", ["other bytes", "another process"])
def test_a_checkpoint_not_as_written_is_loaded_before_rotation(tmp_path, monkeypatch, change):
    state = {"next_generation": 1, "x": np.arange(100.0)}
    runs.save_checkpoint(tmp_path, state)
    ck = tmp_path / runs.CHECKPOINT
    if change == "other bytes":  # a good checkpoint, but not the one this process wrote last
        other = tmp_path / "other"
        other.mkdir()
        runs.save_checkpoint(other, dict(state, next_generation=7))
        ck.write_bytes((other / runs.CHECKPOINT).read_bytes())
    else:  # a resumed run: nothing written by this process yet
        monkeypatch.setattr(runs, "written_checkpoints", {})
    loads = count_loads(monkeypatch)
    runs.save_checkpoint(tmp_path, dict(state, next_generation=2))
    assert loads == [str(ck)]


def test_plain_entries_are_stored_pickled_and_come_back_as_they_were(tmp_path):
    bodies = [
        {"id": i, "fitness_history": [[g, g / 10] for g in range(5)], "morphology": {"nodes": [1, 2]}} for i in range(9)
    ]
    state = {"next_generation": 3, "bodies": bodies, "w": torch.arange(4.0)}
    runs.save_checkpoint(tmp_path, state, plain=("bodies",))
    raw = torch.load(tmp_path / runs.CHECKPOINT, weights_only=False)
    assert set(raw["bodies"]) == {runs.PICKLED} and isinstance(raw["bodies"][runs.PICKLED], bytes)
    back = runs.load_checkpoint(tmp_path)
    assert back["bodies"] == bodies and torch.equal(back["w"], state["w"]) and runs.INTEGRITY not in back
    # the digest covers the pickled bytes: one flipped byte in them is caught, not unpickled into a wrong body
    raw["bodies"][runs.PICKLED] = raw["bodies"][runs.PICKLED].replace(b"fitness_history", b"fitness_histerx")
    torch.save(raw, tmp_path / runs.CHECKPOINT)
    (tmp_path / runs.CHECKPOINT_PREV).unlink(missing_ok=True)
    with pytest.raises(runs.RunDirError, match="digest"):
        runs.load_checkpoint(tmp_path, warn=lambda m: None)
