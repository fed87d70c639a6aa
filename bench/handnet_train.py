"""Hand-configuration learning (thesis chapter 6) on a synthetic data set of the thesis's size.

Prints `name: value` lines. 1,500 ray-cast Shadow Hand images (1,200 train, 300 test, 32 x 32,
7 classes); a 1,024-200-7 perceptron trained 30 epochs with per-pattern back-propagation (the
thesis's algorithm, computed exactly in blocks: see handnet/training.py), against OpenCV's
cv2.ml.ANN_MLP trained by BACKPROP on the same arrays in the same run (its default
dw_scale 0.1 and a smaller 0.001, both 30 epochs). Then the thesis's experiment, Perlin against
uniform initialisation over 5 seeds with everything else equal, and the two ideas of its 6.6:
HOG features and Gaussian-smoothed targets. RMSE is over all outputs against the one-hot test
targets unless named otherwise; `*_progress_mae` is the mean error of the decoded 0..1 progress,
the value live use sends to a channel, and decides whether an option "helps".
Finally live_frame_ms: preprocessing plus prediction of one 640 x 480 SR305 frame (a
synthetic full frame when ../shared is absent). The convergence plot (figure 6.6) and weight
images (figures 6.8, 6.9) are written to a temporary folder, printed as figures_dir.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from motionnet.handnet.delta_rule import per_pattern_learner  # noqa: E402
from motionnet.handnet.features import Features  # noqa: E402
from motionnet.handnet.gesture import GestureModel  # noqa: E402
from motionnet.handnet.labels import decode_progress  # noqa: E402
from motionnet.handnet.live import LivePredictor  # noqa: E402
from motionnet.handnet.mlp import TwoLayerPerceptron  # noqa: E402
from motionnet.handnet.plots import convergence_plot, weight_evolution  # noqa: E402
from motionnet.handnet.preprocess import CaptureVolume, volume_at_click  # noqa: E402
from motionnet.handnet.sources import PngFolderSource  # noqa: E402
from motionnet.handnet.synthetic_dataset import SyntheticSettings, synthetic_dataset  # noqa: E402
from motionnet.handnet.training import TrainingConfig, train  # noqa: E402

SHARED = ROOT.parent / "shared" / "realdata"
HAND_MODEL = SHARED / "mujoco" / "shadow_hand"
SR305 = SHARED / "depth_hands" / "sr305_custom" / "20210326-231615"
TRAIN, TEST, HIDDEN, CLASSES, EPOCHS = 1200, 300, 200, 7, 30
PER_IMAGE_SAMPLE = 150  # images the one-process per-image figures are timed over
CONFIG = TrainingConfig(learning_rate=0.02, momentum=0.5, weight_decay=0.0, epochs=EPOCHS)
SEEDS = 5
PERLIN_SEEDS = 10  # seed nodes per axis (thesis 6.4.3)
SNAPSHOTS = (0, 1, 5, 30)


def show(name: str, value) -> None:
    print(f"{name}: {value:.4f}" if isinstance(value, float) else f"{name}: {value}", flush=True)


def evaluate(network: TwoLayerPerceptron, inputs: np.ndarray, onehot: np.ndarray,
             progress: np.ndarray) -> tuple[float, float, float]:
    outputs = network.predict(inputs)
    rmse = float(np.sqrt(np.mean((outputs - onehot) ** 2)))
    accuracy = float(np.mean(outputs.argmax(1) == onehot.argmax(1)))
    mae = float(np.mean(np.abs(decode_progress(outputs) - progress)))
    return rmse, accuracy, mae


def ours(train_x, train_t, test_x, test_t, init="uniform", seed=0, config=CONFIG):
    network = TwoLayerPerceptron.create(train_x.shape[1], HIDDEN, CLASSES, init=init,
                                        perlin_seeds=PERLIN_SEEDS, seed=seed)
    config = TrainingConfig(**{**config.__dict__, "seed": seed})
    return train(network, train_x, train_t, test_x, test_t, config)


def opencv_ann(train_x, train_t, test_x, dw_scale: float) -> tuple[float, np.ndarray]:
    ann = cv2.ml.ANN_MLP_create()
    ann.setLayerSizes(np.array([train_x.shape[1], HIDDEN, CLASSES]))
    ann.setActivationFunction(cv2.ml.ANN_MLP_SIGMOID_SYM, 0, 0)
    ann.setTrainMethod(cv2.ml.ANN_MLP_BACKPROP, dw_scale, 0.1)
    ann.setTermCriteria((cv2.TERM_CRITERIA_MAX_ITER, EPOCHS, 0))
    began = time.perf_counter()
    ann.train(cv2.ml.TrainData_create(train_x, cv2.ml.ROW_SAMPLE, train_t))
    seconds = time.perf_counter() - began
    return seconds, ann.predict(test_x)[1]


def live_frame_ms(model: GestureModel, settings: SyntheticSettings) -> tuple[float, str]:
    if SR305.is_dir():
        source = PngFolderSource.sr305(SR305)
        frame = source.read()
        volume = volume_at_click(frame, 270, 285, 0.25)  # the palm in 0.png
        name = "sr305 640x480"
    else:
        camera = settings.camera()
        frame = camera.capture(12345, full_frame=True)
        volume = CaptureVolume(frame.volume_center, settings.placement.volume_size_m)
        name = "synthetic 640x480"
    predictor = LivePredictor(model, volume, follow_hand=False)
    predictor.update(frame)
    times = []
    for _ in range(60):
        began = time.perf_counter()
        predictor.update(frame)
        times.append(time.perf_counter() - began)
    return statistics.median(times) * 1e3, name


def main() -> None:
    if not HAND_MODEL.is_dir():
        sys.exit(f"no Shadow Hand model at {HAND_MODEL} (../shared is absent)")
    settings = SyntheticSettings(str(HAND_MODEL))
    show("load_average_1min", os.getloadavg()[0])  # these machines are shared
    began = time.perf_counter()
    data = synthetic_dataset(settings, TRAIN + TEST, CLASSES, seed=2026, workers=2)
    show("dataset_images", len(data))
    show("dataset_s", time.perf_counter() - began)
    show("dataset_workers", 2)
    # one process, per image, timed over PER_IMAGE_SAMPLE images: the figure is a rate, and
    # 1,500 more images on one process would double the bench's time
    began = time.perf_counter()
    synthetic_dataset(settings, PER_IMAGE_SAMPLE, CLASSES, seed=1, workers=1)
    show("dataset_one_process_ms_per_image",
         (time.perf_counter() - began) * 1e3 / PER_IMAGE_SAMPLE)
    began = time.perf_counter()
    coarse = SyntheticSettings(str(HAND_MODEL), geometry="collision")
    synthetic_dataset(coarse, PER_IMAGE_SAMPLE, CLASSES, seed=1, workers=1)
    show("dataset_collision_geometry_one_process_ms_per_image",
         (time.perf_counter() - began) * 1e3 / PER_IMAGE_SAMPLE)
    figures = Path(tempfile.mkdtemp(prefix="handnet_bench_"))
    train_set, test_set = data.subset(np.arange(TRAIN)), data.subset(np.arange(TRAIN, TRAIN + TEST))
    depth = Features("depth")
    train_x, test_x = depth(train_set.images), depth(test_set.images)
    train_t, test_t = train_set.targets(), test_set.targets()
    test_p = test_set.progress
    show("constant_zero_rmse", float(np.sqrt(np.mean(test_t ** 2))))

    result = ours(train_x, train_t, test_x, test_t)
    rmse, accuracy, mae = evaluate(result.network, test_x, test_t, test_p)
    learner = per_pattern_learner(result.network.w_hidden, result.network.w_output,
                                  CONFIG.learning_rate, CONFIG.momentum, CONFIG.weight_decay,
                                  CONFIG.block)
    show("train_mode", f"per-pattern, exact ({type(learner).__name__}, blocks of "
                       f"{CONFIG.block})")
    show("train_s", result.seconds)
    show("test_rmse", rmse)
    show("train_rmse", result.train_rmse[-1])
    show("test_accuracy", accuracy)
    show("test_progress_mae", mae)
    show("test_rmse_decreased", result.test_rmse[-1] < result.test_rmse[0])
    convergence_plot(result.train_rmse, result.test_rmse, figures / "convergence.png")

    batch = ours(train_x, train_t, test_x, test_t, config=TrainingConfig(
        **{**CONFIG.__dict__, "batch_size": 8, "learning_rate": 0.1}))
    show("minibatch8_train_s", batch.seconds)
    show("minibatch8_test_rmse", evaluate(batch.network, test_x, test_t, test_p)[0])

    cv_seconds, cv_out = opencv_ann(train_x, train_t, test_x, 0.1)
    cv_rmse = float(np.sqrt(np.mean((cv_out - test_t) ** 2)))
    show("cv2_ann_train_s", cv_seconds)
    show("cv2_ann_test_rmse", cv_rmse)
    show("cv2_ann_test_rmse_clipped", float(np.sqrt(np.mean((np.clip(cv_out, 0, 1) - test_t)
                                                            ** 2))))
    small_seconds, small_out = opencv_ann(train_x, train_t, test_x, 0.001)
    show("cv2_ann_dw0.001_train_s", small_seconds)
    show("cv2_ann_dw0.001_test_rmse", float(np.sqrt(np.mean((small_out - test_t) ** 2))))
    show("train_time_ratio_vs_cv2", result.seconds / cv_seconds)
    show("test_rmse_ratio_vs_cv2", rmse / cv_rmse)
    show("ours_at_most_cv2_rmse", rmse <= cv_rmse)
    show("ours_at_most_cv2_time", result.seconds <= cv_seconds)

    snapshot_config = TrainingConfig(**{**CONFIG.__dict__, "snapshot_epochs": SNAPSHOTS})
    for init in ("perlin", "uniform"):
        runs = [ours(train_x, train_t, test_x, test_t, init=init, seed=seed,
                     config=snapshot_config) for seed in range(SEEDS)]
        finals = [evaluate(r.network, test_x, test_t, test_p)[0] for r in runs]
        show(f"{init}_test_rmse", statistics.mean(finals))
        show(f"{init}_test_rmse_sd", statistics.stdev(finals))
        show(f"{init}_test_rmse_epoch5", statistics.mean(r.test_rmse[5] for r in runs))
        weight_evolution(runs[0].snapshots, 0, path=figures / f"weights_{init}.png")
    show("perlin_seed_nodes", PERLIN_SEEDS)

    hog = Features("hog")
    hog_train, hog_test = hog(train_set.images), hog(test_set.images)
    hog_result = ours(hog_train, train_t, hog_test, test_t)
    hog_rmse, hog_accuracy, hog_mae = evaluate(hog_result.network, hog_test, test_t, test_p)
    show("hog_inputs", hog.size)
    show("hog_train_s", hog_result.seconds)
    show("hog_test_rmse", hog_rmse)
    show("hog_test_accuracy", hog_accuracy)
    show("hog_progress_mae", hog_mae)
    show("hog_helps", hog_mae < mae)

    smooth_t = train_set.targets("gaussian")
    smooth = ours(train_x, smooth_t, test_x, test_set.targets("gaussian"))
    smooth_rmse, smooth_accuracy, smooth_mae = evaluate(smooth.network, test_x, test_t, test_p)
    show("smoothed_targets_test_rmse", smooth_rmse)
    show("smoothed_targets_own_test_rmse", smooth.test_rmse[-1])
    show("smoothed_targets_test_accuracy", smooth_accuracy)
    show("smoothed_targets_progress_mae", smooth_mae)
    show("smoothed_targets_help", smooth_mae < mae)

    model = GestureModel(result.network, depth, CLASSES)
    milliseconds, frame_name = live_frame_ms(model, settings)
    show("live_frame", frame_name)
    show("live_frame_ms", milliseconds)
    show("figures_dir", figures)


if __name__ == "__main__":
    main()
