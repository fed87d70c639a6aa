"""Shared data for the handnet tests: the real SR305 frames, the Shadow Hand model, and a small
synthetic data set (the full-size one is bench/handnet_train.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
REALDATA = ROOT.parent / "shared" / "realdata"
SR305 = REALDATA / "depth_hands" / "sr305_custom"
SHADOW_HAND = REALDATA / "mujoco" / "shadow_hand"

# Palm centres (u, v) read by eye from each frame, the oracle for "the hand was found"
PALMS = {
    "20210326-230536": {"30": (295, 305), "50": (320, 285), "70": (305, 262), "90": (318, 258),
                        "110": (250, 235), "130": (265, 220), "150": (285, 258),
                        "170": (255, 243)},
    "20210326-231615": {"0": (270, 285), "20": (330, 300), "40": (310, 300), "60": (315, 300),
                        "80": (315, 290), "100": (320, 300), "140": (315, 290),
                        "160": (325, 293), "180": (330, 290), "200": (335, 285),
                        "220": (340, 293)},
}


@pytest.fixture(scope="session")
def palms() -> dict[str, dict[str, tuple[int, int]]]:
    return PALMS


@pytest.fixture(scope="session")
def sr305_dir() -> Path:
    if not SR305.is_dir():
        pytest.skip(f"real SR305 frames not found at {SR305} (../shared is absent)")
    return SR305


@pytest.fixture(scope="session")
def shadow_hand_dir() -> Path:
    if not (SHADOW_HAND / "right_hand.xml").is_file():
        pytest.skip(f"Shadow Hand model not found at {SHADOW_HAND} (../shared is absent)")
    return SHADOW_HAND


@pytest.fixture(scope="session")
def hand(shadow_hand_dir):
    from motionnet.handnet.shadow_hand import ShadowHand

    return ShadowHand(shadow_hand_dir)


@pytest.fixture(scope="session")
def camera(hand):
    from motionnet.handnet.synthetic import SyntheticDepthCamera

    return SyntheticDepthCamera(hand, rays=48)


@pytest.fixture(scope="session")
def small_dataset(shadow_hand_dir):
    """400 synthetic 16 x 16 images, 5 classes: enough to see learning, quick to make."""
    from motionnet.handnet.preprocess import PreprocessConfig
    from motionnet.handnet.synthetic_dataset import SyntheticSettings, synthetic_dataset

    settings = SyntheticSettings(str(shadow_hand_dir), rays=48)
    return synthetic_dataset(settings, 400, classes=5, seed=7,
                             config=PreprocessConfig(image_size=16))


@pytest.fixture(scope="session")
def small_split(small_dataset):
    from motionnet.handnet.features import Features

    train, test = small_dataset.subset(np.arange(320)), small_dataset.subset(np.arange(320, 400))
    features = Features("depth", 16)
    return (features(train.images), train.targets(), features(test.images), test.targets(),
            train, test)
