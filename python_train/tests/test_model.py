import numpy as np
import pytest
import torch

from specunion_train.model import ModelConfig, UnionTransformer, build_model, count_parameters, offsets
from specunion_train.train import union_loss


def spectra(n: int, seed: int, scale: float = 100.0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.cumsum(torch.rand(n, 20, generator=g) * scale / 20, dim=1)


def test_offsets_invert_cumsum():
    lam = spectra(4, 0)
    assert torch.allclose(torch.cumsum(offsets(lam), dim=1), lam)


def test_faithful_parameter_count():
    n = count_parameters(UnionTransformer(ModelConfig(variant="faithful")))
    assert 175_000 <= n <= 185_000, n


@pytest.mark.parametrize("variant", ["faithful", "transformer", "mlp"])
def test_exactly_commutative(variant):
    torch.manual_seed(0)
    m = build_model(ModelConfig(variant=variant)).eval()
    a, b = spectra(8, 1), spectra(8, 2)
    with torch.no_grad():
        assert torch.equal(m(a, b), m(b, a))


@pytest.mark.parametrize("variant,gain", [("transformer", 1.0), ("transformer", 20.0), ("mlp", 20.0)])
def test_scale_equivariant_and_ascending(variant, gain):
    torch.manual_seed(0)
    m = build_model(ModelConfig(variant=variant, input_gain=gain)).eval()
    a, b = spectra(8, 3), spectra(8, 4, 300.0)
    with torch.no_grad():
        base = m(a, b)
        for c in (1e-6, 0.25, 7.0, 1e6):  # a mesh in millimetres has eigenvalues 1e-6 of metres
            torch.testing.assert_close(m(a * c, b * c), base * c, rtol=1e-5, atol=0)
    assert (torch.diff(base, dim=1) >= 0).all() and (base > 0).all()


@pytest.mark.parametrize("loss", ["rel_mse", "log_mse"])
def test_relative_losses_are_scale_invariant(loss):
    torch.manual_seed(0)
    m = UnionTransformer(ModelConfig(variant="transformer", input_gain=20.0)).eval()
    a, b = spectra(8, 7), spectra(8, 8)
    u = torch.minimum(a, b) * 0.6
    u[:, 0] = 0.0  # a closed union: λ_1 = 0 is held to 1e-3 s
    with torch.no_grad():
        base = union_loss(m, a, b, u, loss=loss).item()
        for c in (1e-6, 1e3):
            assert union_loss(m, a * c, b * c, u * c, loss=loss).item() == pytest.approx(base, rel=1e-4)
    with pytest.raises(ValueError):
        union_loss(m, a, b, u, loss="nope")


def test_log_loss_charges_too_high_and_too_low_alike():
    a, b = spectra(4, 9), spectra(4, 10)
    pred = torch.minimum(a, b) * 0.6

    def fixed(x, y):
        return pred

    high = union_loss(fixed, a, b, pred / 1.25, loss="log_mse").item()
    low = union_loss(fixed, a, b, pred * 1.25, loss="log_mse").item()
    assert high == pytest.approx(np.log(1.25) ** 2, rel=1e-6) and low == pytest.approx(high, rel=1e-6)
    # rel_mse leans low: 1.25× too high costs 0.0625, 1.25× too low 0.04.
    assert union_loss(fixed, a, b, pred / 1.25, loss="rel_mse").item() == pytest.approx(0.0625, rel=1e-6)
    assert union_loss(fixed, a, b, pred * 1.25, loss="rel_mse").item() == pytest.approx(0.04, rel=1e-6)


@pytest.mark.parametrize("variant,loss,lr,steps", [("faithful", "mse", 2e-3, 10), ("transformer", "rel_mse", 5e-4, 30),
                                                        ("transformer", "log_mse", 5e-4, 30), ("mlp", "rel_mse", 1e-3, 30)])
def test_training_steps_lower_the_loss(variant, loss, lr, steps):
    torch.manual_seed(0)
    m = build_model(ModelConfig(variant=variant, input_gain=20.0, dropout=0.0))
    a, b = spectra(16, 5), spectra(16, 6)
    u = torch.minimum(a, b) * 0.6
    opt = torch.optim.Adam(m.parameters(), lr=lr)
    m.eval()
    with torch.no_grad():
        before = union_loss(m, a, b, u, loss=loss).item()
    m.train()
    for _ in range(steps):
        value = union_loss(m, a, b, u, both_orders=False, loss=loss)
        opt.zero_grad()
        value.backward()
        torch.nn.utils.clip_grad_norm_(m.parameters(), 10.0)
        opt.step()
    m.eval()
    with torch.no_grad():
        after = union_loss(m, a, b, u, loss=loss).item()
    assert after < 0.4 * before, (before, after)


def test_time_budget_stops_at_a_cycle_end() -> None:
    from specunion_train.train import TrainConfig, cycle_ends, next_stop

    cfg = TrainConfig(minutes=20.0)  # 1200 s; cycle ends 10, 30, 70, 150
    assert cycle_ends(10, 2, 200) == [10, 30, 70, 150]
    assert next_stop(1, 500.0, cfg) == 10  # the first cycle always runs
    assert next_stop(10, 30.0, cfg) == 30  # 30 × 30 s = 900 s fits
    assert next_stop(30, 30.0, cfg) == 30  # 70 × 30 s = 2100 s does not: stop here


def test_mlp_takes_a_closed_part():
    """A closed part (λ_1 = 0, a whole body) is held to the log floor, not −∞."""
    torch.manual_seed(0)
    m = build_model(ModelConfig(variant="mlp", input_gain=20.0)).eval()
    a, b = spectra(4, 11), spectra(4, 12)
    a[:, 0] = 0.0
    with torch.no_grad():
        out = m(a, b)
    assert torch.isfinite(out).all() and (out > 0).all()
