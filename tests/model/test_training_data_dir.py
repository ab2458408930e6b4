"""Where the training data is looked for, and what a missing one says (model/training/data.py,
motion/paths.py)."""

import pytest

from model.training.data import check_data_dir, iter_archive
from motion.paths import bandai_dir, bandai_subset_dir, samples_dir
from service.cli import main


def test_the_full_data_is_found_through_stylize_shared_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("STYLIZE_SHARED_DIR", str(tmp_path))
    assert bandai_dir() == tmp_path / "data" / "bandai-namco"
    # The repository's own data does not move with the setting.
    assert (samples_dir() / "bvh" / "xia_neutral_16_000.bvh").is_file()
    assert (bandai_subset_dir() / "dataset-1.tar.xz").is_file()


def test_the_subset_has_the_full_datas_layout():
    check_data_dir(bandai_subset_dir())  # archives and label lists
    stems = [stem for stem, data, _ in iter_archive(bandai_subset_dir() / "dataset-2.tar.xz")]
    assert len(stems) == 2 * 30  # each clip's BVH and JSON label


def test_a_missing_data_folder_names_what_is_missing(tmp_path):
    (tmp_path / "cfg-1").mkdir()
    (tmp_path / "cfg-1" / "content_label.txt").write_text("")
    with pytest.raises(FileNotFoundError) as info:
        check_data_dir(tmp_path)
    message = info.value.strerror
    assert "dataset-1.tar.xz, dataset-2.tar.xz" in message
    assert "cfg-1/style_label.txt" in message and "cfg-1/content_label.txt" not in message
    assert "STYLIZE_SHARED_DIR" in message and info.value.filename == str(tmp_path)


def test_stylize_data_prepare_without_the_data_exits_2_saying_so(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("STYLIZE_SHARED_DIR", str(tmp_path))
    assert main(["data", "prepare", "--output", str(tmp_path / "cache.npz")]) == 2
    err = capsys.readouterr().err
    assert "Bandai Namco training data is not there" in err
    assert str(tmp_path / "data" / "bandai-namco") in err
    assert not (tmp_path / "cache.npz").exists()
