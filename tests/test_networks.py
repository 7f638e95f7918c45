"""The hand-written backward of the stacked ReLU MLPs against autograd's."""

from __future__ import annotations

import pytest
import torch

from maple_cli.agents.networks import relu_stack


def _autograd_stack(x, ws, bs):
    h = x.expand(ws[0].shape[0], *x.shape) if x.dim() == 2 else x
    for i, (w, b) in enumerate(zip(ws, bs, strict=True)):
        h = torch.baddbmm(b, h, w)
        if i < len(ws) - 1:
            h = torch.relu(h)
    return h


@pytest.mark.parametrize(
    ("shared", "out", "full_bias", "frozen"),
    [(True, 6, False, False), (False, 1, False, False), (True, 1, True, True),
     (False, 6, True, False), (True, 6, False, True)],
)  # fmt: skip
def test_gradients_match_autograd(shared: bool, out: int, full_bias: bool, frozen: bool) -> None:
    g = torch.Generator().manual_seed(0)
    n, rows, sizes = 3, 40, [5, 16, 16, out]
    x = torch.randn(*(() if shared else (n,)), rows, sizes[0], generator=g, dtype=torch.float64)
    ws = [torch.randn(n, a, b, generator=g, dtype=torch.float64) / a**0.5
          for a, b in zip(sizes[:-1], sizes[1:], strict=True)]  # fmt: skip
    bs = [torch.randn(n, rows if (full_bias and i == 0) else 1, b, generator=g,
                      dtype=torch.float64) for i, b in enumerate(sizes[1:])]  # fmt: skip
    leaves = [x, *ws, *bs]
    for t in leaves:
        t.requires_grad_(True)
    if frozen:
        ws_in, bs_in = [w.detach() for w in ws], [b.detach() for b in bs]
    else:
        ws_in, bs_in = ws, bs
    upstream = torch.randn(n, rows, out, generator=g, dtype=torch.float64)
    ours = torch.autograd.grad(
        (relu_stack(x, ws_in, bs_in) * upstream).sum(), leaves, allow_unused=True
    )
    ref = torch.autograd.grad(
        (_autograd_stack(x, ws_in, bs_in) * upstream).sum(), leaves, allow_unused=True
    )
    torch.testing.assert_close(relu_stack(x, ws_in, bs_in), _autograd_stack(x, ws_in, bs_in))
    for a, b in zip(ours, ref, strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            torch.testing.assert_close(a, b)
    assert (ours[1] is None) == frozen  # detached weights get no gradient


def test_gradcheck() -> None:
    g = torch.Generator().manual_seed(1)
    x = torch.randn(2, 7, 3, generator=g, dtype=torch.float64, requires_grad=True)
    ws = [torch.randn(2, 3, 4, generator=g, dtype=torch.float64, requires_grad=True),
          torch.randn(2, 4, 1, generator=g, dtype=torch.float64, requires_grad=True)]  # fmt: skip
    bs = [torch.randn(2, 1, 4, generator=g, dtype=torch.float64, requires_grad=True),
          torch.randn(2, 1, 1, generator=g, dtype=torch.float64, requires_grad=True)]  # fmt: skip
    assert torch.autograd.gradcheck(lambda *t: relu_stack(t[0], list(t[1:3]), list(t[3:])),
                                    (x, *ws, *bs))  # fmt: skip
