import pytest
import torch

from huma.rl.ppo import PPOConfig, ppo_loss
from huma.rl.storage import RolloutStorage
from huma.rl.toyenv import ToyGoalEnv
from huma.rl.train import TrainConfig, Trainer, with_overrides


def test_gae_matches_hand_computed_values():
    st = RolloutStorage(3, 1, 4, (2, 2))
    st.rewards[:, 0] = torch.tensor([1.0, 0.0, 2.0])
    st.values[:3, 0] = torch.tensor([0.5, 0.2, 0.1])
    st.masks[:, 0] = torch.tensor([0.0, 1.0, 0.0, 1.0])  # the episode ended after step 1
    st.step = 3
    g, lam = 0.9, 0.5
    st.compute_gae(torch.tensor([0.3]), gamma=g, tau=lam)
    d2 = 2.0 + g * 0.3 - 0.1
    d1 = 0.0 + g * 0 * 0.1 - 0.2  # no bootstrap across the episode end
    d0 = 1.0 + g * 0.2 - 0.5
    a2, a1 = d2, d1
    a0 = d0 + g * lam * a1
    assert torch.allclose(st.advantages[:, 0], torch.tensor([a0, a1, a2]))
    assert torch.allclose(st.returns[:, 0], torch.tensor([a0 + 0.5, a1 + 0.2, a2 + 0.1]))


def test_ppo_loss_clips_the_ratio_and_sums_like_falcon():
    cfg = PPOConfig()
    old = torch.zeros(2)
    new = torch.log(torch.tensor([1.5, 0.5])).requires_grad_()
    adv = torch.tensor([1.0, 1.0])
    v_old, ret = torch.tensor([0.0, 0.0]), torch.tensor([1.0, 1.0])
    v_new = torch.tensor([0.5, 0.1])
    ent = torch.tensor([1.0, 1.0])
    out = ppo_loss(new, old, adv, v_new, v_old, ret, ent, torch.tensor(0.05), cfg)
    # min(1.5·1, 1.2·1) = 1.2 ; min(0.5, 0.8) = 0.5
    assert out["action"].item() == pytest.approx(-(1.2 + 0.5) / 2)
    # clipped value: V_clip = clip(0.5, ±0.2) = 0.2 -> max(0.25, 0.64) = 0.64 ; second: max(0.81, 0.81)
    assert out["value"].item() == pytest.approx(0.5 * (0.64 + 0.81) / 2)
    expected = 0.5 * out["value"] + out["action"] - 0.01 * 1.0 + 0.05
    assert out["total"].item() == pytest.approx(expected.item())
    out["action"].backward()
    assert new.grad[0].item() == 0.0  # clipped sample has no gradient
    assert new.grad[1].item() != 0.0


def test_a_few_ppo_updates_raise_the_return(tmp_path, tiny):
    """Seeded: on goals roughly ahead, PPO learns to walk to them within a dozen updates."""
    cfg = with_overrides(TrainConfig(net="tiny", num_envs=8, seed=0, checkpoint_interval=1000),
                         ppo_num_steps=32, ppo_lr=2e-3, ppo_ppo_epoch=4, ppo_max_grad_norm=0.5)
    env = ToyGoalEnv(cfg.num_envs, 32, max_steps=30, seed=0, goal_bearing=0.2)
    trainer = Trainer(cfg, env, tmp_path, progress=False)
    per_step = []
    for _ in range(12):
        trainer.train_update()
        per_step.append(float(trainer.collector.storage.rewards.mean()))
    early, late = sum(per_step[:3]) / 3, sum(per_step[-3:]) / 3
    assert late > 2 * early, per_step


def test_kickstart_term_adds_the_experts_negative_log_likelihood():
    cfg = PPOConfig(kickstart_coef=0.5)
    args = (torch.zeros(2), torch.zeros(2), torch.ones(2), torch.zeros(2), torch.zeros(2), torch.ones(2),
            torch.ones(2), torch.tensor(0.0), cfg)
    plain = ppo_loss(*args)
    nll = torch.tensor([0.2, 1.0])
    kicked = ppo_loss(*args, kickstart=nll)
    assert kicked["kickstart"].item() == pytest.approx(0.6)
    assert kicked["total"].item() == pytest.approx(plain["total"].item() + 0.5 * 0.6)
    assert "kickstart" not in plain


def test_kickstarted_ppo_needs_an_expert_and_moves_towards_it(tmp_path, tiny):
    from huma.errors import HumaError
    from huma.rl.toyenv import toy_expert

    cfg = with_overrides(TrainConfig(net="tiny", num_envs=8, seed=0, checkpoint_interval=1000),
                         ppo_num_steps=32, ppo_lr=2e-3, ppo_ppo_epoch=4, ppo_max_grad_norm=0.5, ppo_kickstart_coef=1.0)
    env = ToyGoalEnv(cfg.num_envs, 32, max_steps=30, seed=0)
    with pytest.raises(HumaError, match="kickstart_coef > 0 needs an expert"):
        Trainer(cfg, env, tmp_path, progress=False)
    trainer = Trainer(cfg, env, tmp_path, progress=False, expert=lambda obs, infos, previous: toy_expert(obs, infos))
    nll = [trainer.train_update()["kickstart"] for _ in range(8)]
    assert nll[-1] < 0.8 * nll[0], nll
