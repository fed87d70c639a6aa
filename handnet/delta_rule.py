"""The generalised delta rule per pattern, computed exactly a block of patterns at a time.

Per pattern, with momentum and weight decay (E = 1/2 |output - target|^2):

    V <- momentum * V - rate * (dE/dW + decay * W);   W <- W + V

Done literally, every pattern costs several passes over the 200 x 1,025 hidden-layer matrix.
Within a block of patterns, though, (W, V) evolve per element by one 2 x 2 linear map M plus
rank-1 gradient terms, so the hidden layer's input for pattern j is the block-start weights
times x_j (one matrix product for the whole block) plus the earlier patterns' deltas weighted by
their inner products with x_j. Only that correction is sequential (hidden x block numbers per
pattern), and the block's update is one matrix product at its end. The output layer is small
and updated directly. Results equal the literal rule to float32 rounding (tests check it).

`ModalBlocks` halves the matrix products further: M's slow mode (eigenvalue near 1) is kept as
a dense matrix, its fast mode (near the momentum) as the last blocks' deltas, dropped once their
weight is below 1e-10. `DenseBlocks` keeps (W, V) whole, for momenta too high for that.
"""

from __future__ import annotations

import numpy as np

TOLERANCE = 1e-10  # fast-mode terms this small are far under float32 rounding
MAX_HISTORY = 6  # blocks of fast-mode history worth keeping before DenseBlocks is cheaper


def step_matrix(rate: float, momentum: float, decay: float) -> np.ndarray:
    """The per-element map (W, V) -> (W', V') without the gradient term."""
    return np.array([[1 - rate * decay, momentum], [-rate * decay, momentum]])


class _Blocks:
    """What both block algorithms share: the output layer and the sequential correction."""

    def __init__(self, w_hidden: np.ndarray, w_output: np.ndarray, rate: float,
                 momentum: float, decay: float, block: int) -> None:
        self.rate, self.momentum, self.decay = (np.float32(v) for v in (rate, momentum, decay))
        self.block_size = block
        self.w2 = np.asarray(w_output, np.float32).copy()
        self.v2 = np.zeros_like(self.w2)
        self.hb = np.ones(w_hidden.shape[0] + 1, np.float32)  # hidden activations + bias
        powers = [np.eye(2)]
        for _ in range(block):
            powers.append(step_matrix(rate, momentum, decay) @ powers[-1])
        self.powers = np.array(powers)  # M^k, k = 0..block
        e = self.powers[:, 0, 0] + self.powers[:, 0, 1]  # a gradient's weight in W k steps on
        lag = np.arange(block)[None, :] - np.arange(block)[:, None] - 1
        # lagged[s, j] = e_(j-1-s) for s < j: how pattern s's delta reaches pattern j's input
        self.lagged = np.where(lag >= 0, e[np.maximum(lag, 0)], 0.0).astype(np.float32)

    def _patterns(self, net_start: np.ndarray, xb: np.ndarray, tb: np.ndarray) -> np.ndarray:
        """Run the block's patterns in order; returns the hidden deltas (hidden, m)."""
        rate, momentum, decay = self.rate, self.momentum, self.decay
        w2, v2, hb = self.w2, self.v2, self.hb
        m = len(xb)
        reach = (rate * self.lagged[:m, :m]) * (xb @ xb.T)
        deltas = np.zeros((len(hb) - 1, m), np.float32)
        h = hb[:-1]
        w2_hidden = w2[:, :-1]  # a view: sees the updates below
        half, one = np.float32(0.5), np.float32(1.0)
        for j in range(m):
            net = net_start[:, j] - deltas @ reach[:, j]  # W x_j with W as after j updates
            np.tanh(net * half, out=h)
            h += one
            h *= half  # logistic
            out = np.tanh((w2 @ hb) * half)
            out += one
            out *= half
            delta_out = (out - tb[j]) * out * (one - out)
            deltas[:, j] = (w2_hidden.T @ delta_out) * (h - h * h)
            v2 *= momentum
            v2 -= np.multiply.outer(rate * delta_out, hb)
            if decay:
                v2 -= (rate * decay) * w2
            w2 += v2
        return deltas


class DenseBlocks(_Blocks):
    """(W, V, grad W, grad V) of the hidden layer in one array: each block's start products,
    end gradients and 2 x 2 update are one BLAS call each."""

    def __init__(self, w_hidden: np.ndarray, w_output: np.ndarray, rate: float,
                 momentum: float, decay: float, block: int) -> None:
        super().__init__(w_hidden, w_output, rate, momentum, decay, block)
        hidden, width = w_hidden.shape
        self.state = np.zeros((4, hidden, width), np.float32)
        self.state[0] = w_hidden
        self.scratch = np.empty((2, hidden * width), np.float32)
        powers = self.powers
        self.a, self.b = powers[:, 0, 0].astype(np.float32), powers[:, 0, 1].astype(np.float32)
        self.e = (powers[:, 0, 0] + powers[:, 0, 1]).astype(np.float32)
        self.f = (powers[:, 1, 0] + powers[:, 1, 1]).astype(np.float32)  # ... and in V

    def hidden_weights(self) -> np.ndarray:
        return self.state[0]

    def block(self, xb: np.ndarray, tb: np.ndarray) -> None:
        state = self.state
        hidden, width = state.shape[1:]
        m = len(xb)
        start = state[:2].reshape(2 * hidden, width) @ xb.T  # W_0 x_j and V_0 x_j for all j
        deltas = self._patterns(start[:hidden] * self.a[:m] + start[hidden:] * self.b[:m],
                                xb, tb)
        # [W; V] <- M^m [W_0; V_0] - rate * sum_s [e; f]_(m-1-s) delta_s x_s^T
        weighted = np.concatenate([deltas * self.e[m - 1::-1][:m],
                                   deltas * self.f[m - 1::-1][:m]])
        np.matmul(weighted, xb, out=state[2:].reshape(2 * hidden, width))
        (a, b), (c, d) = self.powers[m]
        mix = np.array([[a, b, -self.rate, 0.0], [c, d, 0.0, -self.rate]], np.float32)
        np.matmul(mix, state.reshape(4, -1), out=self.scratch)
        state[:2] = self.scratch.reshape(2, hidden, width)


def modes(rate: float, momentum: float, decay: float, block: int
          ) -> tuple[np.ndarray, np.ndarray, int] | None:
    """M's eigenvalues (slow, fast), eigenvectors and blocks of fast-mode history to keep;
    None where the split does not pay (repeated or complex eigenvalues, very high momentum)."""
    if (1 + momentum - rate * decay) ** 2 - 4 * momentum <= 1e-6:
        return None
    values, vectors = np.linalg.eig(step_matrix(rate, momentum, decay))
    order = np.argsort(-np.abs(values))
    values, vectors = values[order].real, vectors[:, order].real
    if np.linalg.cond(vectors) > 1e6 or abs(values[0]) > 1 + 1e-12:
        return None
    fast = abs(values[1])
    history = 0 if fast == 0 else int(np.ceil(np.log(TOLERANCE) / (block * np.log(fast))))
    return None if history > MAX_HISTORY else (values, vectors, history)


class ModalBlocks(_Blocks):
    """The slow mode dense, the fast mode as recent deltas: one product in, one out per block."""

    def __init__(self, w_hidden: np.ndarray, w_output: np.ndarray, rate: float,
                 momentum: float, decay: float, block: int,
                 split: tuple[np.ndarray, np.ndarray, int]) -> None:
        super().__init__(w_hidden, w_output, rate, momentum, decay, block)
        (self.slow, self.fast), vectors, self.history_blocks = split
        inverse = np.linalg.inv(vectors)
        r = inverse @ np.array([-rate, -rate])
        self.slow_gain = vectors[0, 0] * r[0]  # a gradient's weight in the slow part of W
        self.fast_gain = vectors[0, 1] * r[1]  # ... in the fast part
        self.initial_share = vectors[0, 1] * inverse[1, 0]  # W_0's share in the fast mode
        w0 = np.asarray(w_hidden, np.float32)
        self.initial = w0.copy()
        self.dense = ((1 - self.initial_share) * w0).astype(np.float32)  # the slow part
        self.history: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.time = 0  # updates so far

    def hidden_weights(self) -> np.ndarray:
        """W now: the slow part plus the fast part (initial weights, recent deltas)."""
        weights = self.dense.copy()
        initial = self.initial_share * self.fast ** self.time
        if abs(initial) > TOLERANCE:
            weights += np.float32(initial) * self.initial
        for deltas, xb, times in self.history:
            scale = (self.fast_gain * self.fast ** (self.time - times)).astype(np.float32)
            weights += (deltas * scale) @ xb
        return weights

    def block(self, xb: np.ndarray, tb: np.ndarray) -> None:
        m = len(xb)
        t0 = self.time
        lag = np.arange(m)
        net_start = (self.dense @ xb.T) * (self.slow ** lag).astype(np.float32)
        initial = self.initial_share * self.fast ** (t0 + lag)
        if np.abs(initial).max() > TOLERANCE:  # the first blocks only
            net_start += (self.initial @ xb.T) * initial.astype(np.float32)
        for deltas, past, times in self.history:
            weight = (self.fast_gain * self.fast ** (t0 - times)).astype(np.float32)
            reach = (past @ xb.T) * (self.fast ** lag).astype(np.float32)
            net_start += (deltas * weight) @ reach
        deltas = self._patterns(net_start, xb, tb)
        self.dense *= np.float32(self.slow ** m)
        self.dense += (deltas * (self.slow_gain * self.slow ** (m - 1 - lag)).astype(
            np.float32)) @ xb
        self.time = t0 + m
        if self.history_blocks and self.fast_gain:
            self.history.append((deltas, xb, t0 + 1 + lag))
            self.history = self.history[-self.history_blocks:]


def per_pattern_learner(w_hidden: np.ndarray, w_output: np.ndarray, rate: float,
                        momentum: float, decay: float, block: int) -> DenseBlocks | ModalBlocks:
    """The faster exact algorithm for these parameters."""
    split = modes(rate, momentum, decay, block)
    if split is None:
        return DenseBlocks(w_hidden, w_output, rate, momentum, decay, block)
    return ModalBlocks(w_hidden, w_output, rate, momentum, decay, block, split)
