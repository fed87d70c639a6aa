"""The perceptron and back-propagation: exact per-pattern updates against a literal
implementation, learning on synthetic hands, progress and cancel, Perlin init, files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from motionnet.handnet.delta_rule import DenseBlocks, ModalBlocks, per_pattern_learner
from motionnet.handnet.errors import ModelFormatError, ModelShapeError, TrainingError
from motionnet.handnet.features import Features
from motionnet.handnet.mlp import TwoLayerPerceptron, sigmoid
from motionnet.handnet.perlin import perlin_noise, perlin_weights
from motionnet.handnet.training import Trainer, TrainingConfig, rmse, train


def literal_delta_rule(network, inputs, targets, config):
    """The generalised delta rule written out per pattern in float64: the oracle."""
    w1 = network.w_hidden.astype(np.float64)
    w2 = network.w_output.astype(np.float64)
    v1, v2 = np.zeros_like(w1), np.zeros_like(w2)
    rng = np.random.default_rng(config.seed)
    rate, momentum, decay = config.learning_rate, config.momentum, config.weight_decay
    with_bias = np.hstack([inputs, np.ones((len(inputs), 1))])
    for _ in range(config.epochs):
        for i in rng.permutation(len(inputs)):
            x = with_bias[i]
            h = sigmoid(w1 @ x)
            hb = np.append(h, 1.0)
            out = sigmoid(w2 @ hb)
            delta_out = (out - targets[i]) * out * (1 - out)
            delta_hidden = (w2[:, :-1].T @ delta_out) * h * (1 - h)
            v2 = momentum * v2 - rate * (np.outer(delta_out, hb) + decay * w2)
            w2 = w2 + v2
            v1 = momentum * v1 - rate * (np.outer(delta_hidden, x) + decay * w1)
            w1 = w1 + v1
    return w1, w2


def literal_mini_batch(network, inputs, targets, config):
    w1 = network.w_hidden.astype(np.float64)
    w2 = network.w_output.astype(np.float64)
    v1, v2 = np.zeros_like(w1), np.zeros_like(w2)
    rng = np.random.default_rng(config.seed)
    with_bias = np.hstack([inputs, np.ones((len(inputs), 1))])
    for _ in range(config.epochs):
        order = rng.permutation(len(inputs))
        for start in range(0, len(inputs), config.batch_size):
            index = order[start:start + config.batch_size]
            x = with_bias[index]
            h = sigmoid(x @ w1.T)
            hb = np.hstack([h, np.ones((len(x), 1))])
            out = sigmoid(hb @ w2.T)
            delta_out = (out - targets[index]) * out * (1 - out)
            delta_hidden = (delta_out @ w2[:, :-1]) * h * (1 - h)
            for w, v, grad in ((w2, v2, delta_out.T @ hb / len(x)),
                               (w1, v1, delta_hidden.T @ x / len(x))):
                v *= config.momentum
                v -= config.learning_rate * (grad + config.weight_decay * w)
                w += v
    return w1, w2


@pytest.fixture(scope="module")
def toy():
    rng = np.random.default_rng(11)
    inputs = rng.random((150, 30)).astype(np.float32)
    targets = np.eye(4, dtype=np.float32)[rng.integers(0, 4, 150)]
    network = TwoLayerPerceptron.create(30, 10, 4, bounds=(-0.3, 0.3), seed=5)
    return network, inputs, targets


@pytest.mark.parametrize(("momentum", "decay", "block"), [
    (0.0, 0.0, 64), (0.1, 0.01, 16), (0.5, 0.0, 7), (0.9, 0.001, 32), (0.9, 0.0, 64),
    (0.3, 0.2, 5)])
def test_blocked_per_pattern_training_equals_the_literal_rule(toy, momentum, decay, block):
    network, inputs, targets = toy
    config = TrainingConfig(learning_rate=0.3, momentum=momentum, weight_decay=decay, epochs=3,
                            block=block, seed=2)
    result = train(network, inputs, targets, config=config)
    w1, w2 = literal_delta_rule(network, inputs, targets, config)
    moved = np.abs(w1 - network.w_hidden).max()
    assert moved > 0.05  # the weights really changed ...
    assert np.abs(result.network.w_hidden - w1).max() < 2e-5 * max(1.0, moved)  # ... exactly
    assert np.abs(result.network.w_output - w2).max() < 2e-5


def test_both_block_algorithms_are_exercised(toy) -> None:
    network = toy[0]
    kinds = {momentum: type(per_pattern_learner(network.w_hidden, network.w_output, 0.3,
                                                momentum, 0.0, 16))
             for momentum in (0.0, 0.5, 0.9)}
    assert kinds == {0.0: ModalBlocks, 0.5: ModalBlocks, 0.9: DenseBlocks}


def test_mini_batch_option_equals_its_literal_version(toy) -> None:
    network, inputs, targets = toy
    config = TrainingConfig(learning_rate=0.5, momentum=0.3, weight_decay=0.01, epochs=3,
                            batch_size=16)
    result = train(network, inputs, targets, config=config)
    w1, w2 = literal_mini_batch(network, inputs, targets, config)
    assert np.abs(result.network.w_hidden - w1).max() < 2e-5
    assert np.abs(result.network.w_output - w2).max() < 2e-5


def test_rms_error_decreases_on_synthetic_hands(small_split) -> None:
    train_x, train_t, test_x, test_t, _, test = small_split
    network = TwoLayerPerceptron.create(train_x.shape[1], 40, 5, seed=0)
    result = train(network, train_x, train_t, test_x, test_t,
                   TrainingConfig(learning_rate=0.05, momentum=0.5, epochs=15))
    assert len(result.train_rmse) == len(result.test_rmse) == 16
    assert result.train_rmse[-1] < 0.8 * result.train_rmse[0]
    assert result.test_rmse[-1] < result.test_rmse[0]
    zero_output = float(np.sqrt(np.mean(test_t ** 2)))  # predicting "no class" at all
    assert result.test_rmse[-1] < zero_output
    assert np.mean(result.train_rmse[-5:]) < np.mean(result.train_rmse[1:6])
    assert rmse(result.network, test_x, test_t) == pytest.approx(result.test_rmse[-1])
    accuracy = np.mean(result.network.predict(test_x).argmax(1) == test.labels())
    assert accuracy > 1.5 / 5  # well above chance


def test_training_leaves_the_given_network_alone(toy) -> None:
    network, inputs, targets = toy
    before = network.w_hidden.copy()
    train(network, inputs, targets, config=TrainingConfig(epochs=1))
    assert np.array_equal(network.w_hidden, before)


def test_progress_reports_and_cancel_keeps_the_last_whole_epoch(toy) -> None:
    network, inputs, targets = toy
    config = TrainingConfig(learning_rate=0.3, epochs=5, block=32)
    fractions = []
    result = train(network, inputs, targets, inputs, targets, config,
                   progress=lambda p: fractions.append(p.fraction))
    assert fractions == sorted(fractions) and fractions[-1] == pytest.approx(1.0)
    assert not result.cancelled and result.epochs_done == 5

    def cancel_in_third_epoch(progress) -> bool:
        return progress.epoch < 3

    cancelled = train(network, inputs, targets, inputs, targets, config, cancel_in_third_epoch)
    two = train(network, inputs, targets, inputs, targets,
                TrainingConfig(learning_rate=0.3, epochs=2, block=32))
    assert cancelled.cancelled and cancelled.epochs_done == 2
    assert np.allclose(cancelled.network.w_hidden, two.network.w_hidden)
    assert cancelled.test_rmse == two.test_rmse


def test_a_driven_trainer_steps_and_stops_between_steps(toy) -> None:
    network, inputs, targets = toy  # 150 patterns: 5 blocks of 32 per epoch
    config = TrainingConfig(learning_rate=0.3, epochs=4, block=32)
    trainer = Trainer(network, inputs, targets, inputs, targets, config)
    state = trainer.step(blocks=3)
    assert (state.epoch, trainer.completed_epochs) == (1, 0)
    assert state.fraction == pytest.approx(3 / 20)
    state = trainer.step(blocks=10)  # stops at the epoch's end
    assert (state.epoch, trainer.completed_epochs) == (1, 1) and len(state.test_rmse) == 2
    after_one = trainer.network.w_hidden.copy()
    trainer.step(blocks=2)
    trainer.cancel()
    result = trainer.result()
    assert result.cancelled and result.epochs_done == 1
    assert np.array_equal(result.network.w_hidden, after_one)


def test_bad_training_input_is_a_typed_error(toy) -> None:
    network, inputs, targets = toy
    with pytest.raises(TrainingError, match="inputs must be"):
        train(network, inputs[:, :5], targets)
    with pytest.raises(TrainingError, match="targets must be"):
        train(network, inputs, targets[:, :2])
    with pytest.raises(TrainingError, match="learning_rate"):
        TrainingConfig(learning_rate=0.0)
    bad = inputs.copy()
    bad[0, 0] = np.nan
    with pytest.raises(TrainingError, match="NaN"):
        train(network, bad, targets)


def test_perlin_weights_are_bounded_and_correlated_over_rows_and_columns() -> None:
    rng = np.random.default_rng(0)
    weights = perlin_weights(200, 1025, 10, -0.05, 0.05, rng)
    assert weights.min() == pytest.approx(-0.05) and weights.max() == pytest.approx(0.05)
    uniform = rng.uniform(-0.05, 0.05, (200, 1025))

    def neighbour_correlation(matrix, axis):
        a = np.moveaxis(matrix, axis, 0)
        return np.corrcoef(a[1:].ravel(), a[:-1].ravel())[0, 1]

    for axis in (0, 1):
        assert neighbour_correlation(weights, axis) > 0.9
        assert abs(neighbour_correlation(uniform, axis)) < 0.05
    # more seed nodes: finer noise, so neighbouring rows agree less
    coarse = perlin_noise(200, 200, 4, np.random.default_rng(1))
    fine = perlin_noise(200, 200, 40, np.random.default_rng(1))
    assert neighbour_correlation(coarse, 0) > neighbour_correlation(fine, 0)
    with pytest.raises(ValueError):
        perlin_noise(10, 10, 1, rng)


def test_create_initialises_within_bounds() -> None:
    for init in ("uniform", "perlin"):
        net = TwoLayerPerceptron.create(64, 20, 7, init=init, bounds=(-0.2, 0.1), seed=1)
        assert net.w_hidden.shape == (20, 65) and net.w_output.shape == (7, 21)
        assert net.w_hidden.min() >= -0.2 - 1e-6 and net.w_hidden.max() <= 0.1 + 1e-6
    with pytest.raises(ValueError, match="init"):
        TwoLayerPerceptron.create(4, 2, 2, init="gaussian")


def test_save_load_round_trip_and_typed_errors(tmp_path) -> None:
    net = TwoLayerPerceptron.create(1024, 200, 7, seed=3, meta={"classes": 7})
    path = net.save(tmp_path / "net.npz")
    loaded = TwoLayerPerceptron.load(path, inputs=1024, outputs=7)
    assert np.array_equal(loaded.w_hidden, net.w_hidden) and loaded.meta == {"classes": 7}
    x = np.random.default_rng(0).random((3, 1024))
    assert np.allclose(loaded.predict(x), net.predict(x))
    with pytest.raises(ModelShapeError, match="expected 5"):
        TwoLayerPerceptron.load(path, outputs=5)
    header = json.loads(str(np.load(path)["header"]))
    header["hidden"] = 150  # a header that does not match its weights
    with (tmp_path / "wrong.npz").open("wb") as handle:
        np.savez(handle, w_hidden=net.w_hidden, w_output=net.w_output,
                 header=np.array(json.dumps(header)))
    with pytest.raises(ModelShapeError, match="w_hidden is \\(200, 1025\\)"):
        TwoLayerPerceptron.load(tmp_path / "wrong.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a network")
    with pytest.raises(ModelFormatError):
        TwoLayerPerceptron.load(tmp_path / "junk.npz")
    with pytest.raises(ModelShapeError, match="inputs"):
        net.predict(np.zeros(10))


def test_hog_features_are_gradients_of_the_image() -> None:
    hog = Features("hog", 32)
    assert hog.size == 324
    flat = np.full((32, 32), 0.5, np.float32)
    edge = flat.copy()
    edge[:, 16:] = 0.9
    out = hog(np.stack([flat, edge]))
    assert out.shape == (2, 324) and np.isfinite(out).all()
    assert out[0].max() == 0.0 and out[1].max() > 0.1  # no gradient, no feature
    assert Features("depth", 32)(edge).shape == (1024,)
    with pytest.raises(ValueError):
        Features("sift")
