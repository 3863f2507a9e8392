"""Critic targets (Eq. y_t) on hand-computed tiny episodes: terminal mid-batch, time-limit
truncation, padding."""

import pytest
import torch

from ivrl_ros.learning.targets import masked_mean, nstep_returns, td_lambda_returns

G = 0.5
# episode A: 3 steps, terminal at t=2; episode B: 2 steps, truncated by the time limit (t=2 padded)
R = torch.tensor([[1.0, 2.0, 3.0], [1.0, 1.0, 0.0]])
V = torch.tensor([[10.0, 20.0, 30.0, 40.0], [5.0, 6.0, 7.0, 99.0]])  # V[B, 2] = final obs of B
TERM = torch.tensor([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
MASK = torch.tensor([[1.0, 1.0, 1.0], [1.0, 1.0, 0.0]])


def close(a, b):
    torch.testing.assert_close(a, torch.tensor(b), rtol=0, atol=1e-6)


def test_nstep_1():
    y = nstep_returns(R, V, TERM, MASK, G, 1)
    close(y * MASK, [[1 + G * 20, 2 + G * 30, 3.0], [1 + G * 6, 1 + G * 7, 0.0]])


def test_nstep_2():
    y = nstep_returns(R, V, TERM, MASK, G, 2)
    close(
        y * MASK,
        [[1 + G * 2 + G * G * 30, 2 + G * 3, 3.0], [1 + G * 1 + G * G * 7, 1 + G * 7, 0.0]],
    )


def test_nstep_long_is_monte_carlo_with_truncation_bootstrap():
    y = nstep_returns(R, V, TERM, MASK, G, 10)
    close(
        y * MASK, [[1 + G * 2 + G * G * 3, 2 + G * 3, 3.0], [1 + G * 1 + G * G * 7, 1 + G * 7, 0.0]]
    )


def test_td_lambda_half():
    y = td_lambda_returns(R, V, TERM, MASK, G, 0.5)
    a2 = 3.0
    a1 = 2 + G * (0.5 * 30 + 0.5 * a2)
    a0 = 1 + G * (0.5 * 20 + 0.5 * a1)
    b1 = 1 + G * 7
    b0 = 1 + G * (0.5 * 6 + 0.5 * b1)
    close(y * MASK, [[a0, a1, a2], [b0, b1, 0.0]])


@pytest.mark.parametrize("n", [1, 2, 3])
def test_td_lambda_limits_match_nstep(n):
    torch.testing.assert_close(
        td_lambda_returns(R, V, TERM, MASK, G, 0.0) * MASK,
        nstep_returns(R, V, TERM, MASK, G, 1) * MASK,
    )
    torch.testing.assert_close(
        td_lambda_returns(R, V, TERM, MASK, G, 1.0) * MASK,
        nstep_returns(R, V, TERM, MASK, G, 50) * MASK,
    )


@pytest.mark.parametrize(
    "fn",
    [
        lambda v: nstep_returns(R, v, TERM, MASK, G, 3),
        lambda v: td_lambda_returns(R, v, TERM, MASK, G, 0.7),
    ],
)
def test_no_bootstrap_across_terminal_or_from_padding(fn):
    y = fn(V)
    v2 = V.clone()
    v2[0, 3] = -1e6  # value after A's terminal step: must not leak
    v2[1, 3] = 1e6  # padding slot of B: must not leak
    torch.testing.assert_close(fn(v2) * MASK, y * MASK)
    v3 = V.clone()
    v3[1, 2] = 1000.0  # B's final observation value: a truncation bootstraps from it
    assert (fn(v3) * MASK)[1, 1] > (y * MASK)[1, 1] + 1.0


def test_trailing_dims_broadcast():
    # (B, T, n, K) rewards, (B, T+1, n, K) values -> same as per-slice computation
    torch.manual_seed(0)
    r = torch.randn(2, 3, 4, 2)
    v = torch.randn(2, 4, 4, 2)
    for fn in (
        lambda r_, v_: nstep_returns(r_, v_, TERM, MASK, 0.9, 2),
        lambda r_, v_: td_lambda_returns(r_, v_, TERM, MASK, 0.9, 0.8),
    ):
        full = fn(r, v)
        for i in range(4):
            for k in range(2):
                torch.testing.assert_close(full[:, :, i, k], fn(r[:, :, i, k], v[:, :, i, k]))


def test_masked_mean_ignores_padding():
    x = torch.tensor([[1.0, 2.0, 3.0], [4.0, 5.0, 1000.0]])
    assert masked_mean(x, MASK).item() == pytest.approx(15 / 5)
    x3 = torch.ones(2, 3, 4)
    x3[1, 2] = 1e9
    assert masked_mean(x3, MASK).item() == pytest.approx(1.0)


def test_vtrace_on_policy_is_td_lambda():
    from ivrl_ros.learning.targets import vtrace_returns

    torch.manual_seed(0)
    B, T = 3, 6
    r, v = torch.randn(B, T, 2), torch.randn(B, T + 1, 2)
    term = torch.zeros(B, T)
    term[0, 3] = 1.0  # episode 0 ends by an outcome at t = 3
    mask = torch.ones(B, T)
    mask[0, 4:] = 0.0
    mask[1, 5:] = 0.0  # episode 1: cut by the time limit at 5
    y, rho = vtrace_returns(r, v, term, mask, 0.9, 0.8, torch.zeros(B, T), 1.0, 1.0)
    ref = td_lambda_returns(r, v, term, mask, 0.9, 0.8)
    assert torch.allclose((y - ref) * mask[..., None], torch.zeros_like(y), atol=1e-6)
    assert torch.all(rho == 1.0)


def test_vtrace_off_policy_by_hand():
    from ivrl_ros.learning.targets import vtrace_returns

    # one episode of 2 steps cut by the time limit; gamma 0.5, lambda 1
    r = torch.tensor([[1.0, 2.0]])
    v = torch.tensor([[0.5, 1.0, 4.0]])  # V_0, V_1, V(final obs)
    log_rho = torch.log(torch.tensor([[2.0, 0.25]]))  # pi/mu: 2 (clipped to 1), 0.25
    y, rho = vtrace_returns(r, v, torch.zeros(1, 2), torch.ones(1, 2), 0.5, 1.0, log_rho, 1.0, 1.0)
    d1 = 2.0 + 0.5 * 4.0 - 1.0  # 3
    v1 = 1.0 + 0.25 * d1  # rho_1 = 0.25
    d0 = 1.0 + 0.5 * 1.0 - 0.5  # 1
    v0 = 0.5 + 1.0 * d0 + 0.5 * 1.0 * (v1 - 1.0)  # rho_0 = c_0 = 1 (clipped)
    assert y.tolist() == [[pytest.approx(v0), pytest.approx(v1)]]
    assert rho.tolist() == [[1.0, 0.25]]
