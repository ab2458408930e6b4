"""Keypoint models by name: the registry the setting STYLIZE_KEYPOINT_MODEL picks from."""

import pytest

from pose2d import keypoint_models


def test_every_registered_model_loads_and_names_itself():
    for name in keypoint_models.KEYPOINT_MODELS:
        model = keypoint_models.create(name, threads=1)
        assert model.name == name and model.joints and model.input_size > 0


def test_unknown_model_is_refused():
    with pytest.raises(ValueError, match="unknown keypoint model"):
        keypoint_models.create("openpose_gpu")
