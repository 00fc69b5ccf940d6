"""SAC and TD3 that start from a cloned policy (warm start, BC-regularised actor loss).

From scratch, the off-policy algorithms spend their first thousands of steps on uniform
random actions and an actor fitted to an untrained critic; under the braking-force
contract that is far from the damping a behaviour-cloned policy (``imitation.py``)
already gives. The classes of :func:`warm_class` are stable-baselines3's TD3 and SAC
with four optional additions (:func:`warm_class`), all driven by an initial policy ``init`` (an
:class:`~controllers.rl.export.ExportedPolicy`, e.g. the DAgger clone of the washout LQR):

1. **teacher warm-up**: during ``learning_starts`` the plants are acted by ``init`` plus
   Gaussian noise (std ``warmup_noise_std`` of the action range) instead of SB3's
   uniform random actions, so the replay buffer starts with near-teacher transitions;
2. **actor pre-training**: at the first update the actor's deterministic action is
   regressed onto ``init``'s action on replay-buffer observations
   (``bc_pretrain_steps`` Adam steps, MSE), and the TD3 target actor is synchronised;
3. **critic warm-up**: for ``critic_warmup`` env steps after ``learning_starts`` only
   the critics learn (the actor stays the pre-trained clone), so the first actor
   updates follow a value function fitted to the clone's behaviour;
4. **BC-regularised actor loss** (TD3+BC, Fujimoto & Gu 2021, with the Q filter of
   Nair et al. 2018): ``L = -Q(s, pi(s)) / mean|Q| + w * mean(f(s) |pi(s) - a0(s)|^2)
   / mean(|a0|^2)`` with ``a0 = init(s)``, ``w = bc_weight`` and
   ``f(s) = [Q(s, a0) > Q(s, pi(s))]`` when
   ``q_filter`` (the clone's action is kept only where the critic does not already
   prefer the actor's). The BC error is relative to the clone's mean squared action on
   the batch: a damping controller's actions are a few per cent of the range, where
   TD3+BC's absolute error would vanish beside the normalised Q term. SAC uses its own
   actor loss in place of ``-Q`` and the mean action for ``pi``. ``bc_weight = 0``
   gives the algorithm's own actor loss.

Without ``init`` the classes are SB3's TD3 and SAC unchanged (the ``train`` loop is
SB3 2.x's, with the actor loss and the freeze as the only changes).

References
----------
S. Fujimoto, S. Gu, "A minimalist approach to offline reinforcement learning",
NeurIPS 2021. A. Nair et al., "Overcoming exploration in reinforcement learning with
demonstrations", ICRA 2018.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.rl.export import ExportedPolicy
from plant.errors import ParameterError

__all__ = ["WARM_KEYS", "WarmConfig", "torch_policy", "warm_class"]

WARM_KEYS = ("bc_weight", "q_filter", "bc_pretrain_steps", "critic_warmup",
             "warmup_noise_std")
"""Hyper-parameter keys of the warm start (tables ``[sac]`` and ``[td3]``)."""


@dataclass(frozen=True)
class WarmConfig:
    """Warm-start settings (see the module docstring).

    Attributes
    ----------
    bc_weight : float
        Weight ``w`` of the BC term (0: the algorithm's own actor loss).
    q_filter : bool
        Apply the BC term only where ``Q(s, a0) > Q(s, pi(s))``.
    bc_pretrain_steps : int
        Adam steps of actor regression onto ``init`` at the first update.
    critic_warmup : int
        Env steps after ``learning_starts`` with the actor frozen.
    warmup_noise_std : float
        Std of the Gaussian noise on ``init``'s actions during ``learning_starts``
        (fraction of the half action range).
    """

    bc_weight: float = 1.0
    q_filter: bool = False
    bc_pretrain_steps: int = 2000
    critic_warmup: int = 4000
    warmup_noise_std: float = 0.02

    @classmethod
    def from_hyperparams(cls, hp: dict[str, Any]) -> WarmConfig:
        """Read the :data:`WARM_KEYS` of a hyper-parameter dict; check their ranges."""
        d = cls()
        cfg = cls(float(hp.get("bc_weight", d.bc_weight)),
                  bool(hp.get("q_filter", d.q_filter)),
                  int(hp.get("bc_pretrain_steps", d.bc_pretrain_steps)),
                  int(hp.get("critic_warmup", d.critic_warmup)),
                  float(hp.get("warmup_noise_std", d.warmup_noise_std)))
        for name in ("bc_weight", "bc_pretrain_steps", "critic_warmup", "warmup_noise_std"):
            v = getattr(cfg, name)
            if not np.isfinite(v) or v < 0:
                raise ParameterError(f"{name} = {v!r} must be finite and >= 0")
        return cfg


def torch_policy(policy: ExportedPolicy, low: np.ndarray, high: np.ndarray):
    """``policy.forward`` as a frozen torch function of observation batches, returning
    actions rescaled from ``[low, high]`` to SB3's ``[-1, 1]``."""
    import torch

    Ws = [torch.as_tensor(np.asarray(W), dtype=torch.float32) for W in policy.weights]
    bs = [torch.as_tensor(np.asarray(b), dtype=torch.float32) for b in policy.biases]
    p_lo = torch.as_tensor(np.asarray(policy.low), dtype=torch.float32)
    p_hi = torch.as_tensor(np.asarray(policy.high), dtype=torch.float32)
    lo = torch.as_tensor(np.asarray(low), dtype=torch.float32)
    hi = torch.as_tensor(np.asarray(high), dtype=torch.float32)
    mean = var = None
    if policy.obs_mean is not None and policy.obs_var is not None:
        mean = torch.as_tensor(policy.obs_mean, dtype=torch.float32)
        var = torch.as_tensor(policy.obs_var, dtype=torch.float32)

    def f(obs):
        with torch.no_grad():
            h = obs.float()
            if mean is not None and var is not None:
                h = torch.clamp((h - mean) / torch.sqrt(var + policy.obs_eps),
                                -policy.obs_clip, policy.obs_clip)
            for W, b, act in zip(Ws, bs, policy.activations, strict=True):
                h = h @ W.T + b
                if act == "tanh":
                    h = torch.tanh(h)
                elif act == "relu":
                    h = torch.relu(h)
            if policy.post == "squash":
                h = torch.tanh(h)
            if policy.post in ("squash", "unscale"):
                h = p_lo + 0.5 * (h + 1.0) * (p_hi - p_lo)
            else:
                h = torch.clamp(h, p_lo, p_hi)
            return torch.clamp(2.0 * (h - lo) / (hi - lo) - 1.0, -1.0, 1.0)

    return f


class _WarmStart:
    """What the warm TD3 and SAC share (mixed in before the SB3 class)."""

    _warm_init: ExportedPolicy | None = None
    _warm_cfg: WarmConfig = WarmConfig()
    _warm_ref: Any = None
    _warm_pretrained: bool = False
    _warm_rng: np.random.Generator | None = None
    warm_log: dict[str, Any]

    def set_warm_start(self, init: ExportedPolicy | None, cfg: WarmConfig,
                       seed: int = 0) -> None:
        """Start from ``init`` with the settings ``cfg`` (``init=None``: plain SB3, the
        settings are not used)."""
        space = self.action_space  # type: ignore[attr-defined]
        if init is not None:
            n_obs = int(np.prod(self.observation_space.shape))  # type: ignore[attr-defined]
            if init.n_obs != n_obs or init.n_act != space.shape[0]:
                raise ParameterError(
                    f"init_policy maps {init.n_obs} observations to {init.n_act} actions; "
                    f"the env has {n_obs} and {space.shape[0]}")
            self._warm_ref = torch_policy(init, space.low, space.high)
        self._warm_init, self._warm_cfg = init, cfg
        self._warm_pretrained = init is None
        self._warm_rng = np.random.default_rng(seed)
        self.warm_log = {"pretrain_mse": None, "bc_share": []}

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(),  # type: ignore[misc]
                "_warm_init", "_warm_ref", "_warm_rng", "warm_log"]

    def _sample_action(self, learning_starts: int, action_noise=None, n_envs: int = 1):
        init = self._warm_init
        if init is None or self.num_timesteps >= learning_starts:  # type: ignore[attr-defined]
            return super()._sample_action(learning_starts, action_noise, n_envs)  # type: ignore[misc]
        assert self._warm_rng is not None
        obs = np.asarray(self._last_obs)  # type: ignore[attr-defined]
        a = np.asarray(init.forward(obs), float).reshape(n_envs, -1)
        space = self.action_space  # type: ignore[attr-defined]
        scaled = 2.0 * (a - space.low) / (space.high - space.low) - 1.0
        scaled = np.clip(scaled + self._warm_cfg.warmup_noise_std
                         * self._warm_rng.standard_normal(scaled.shape), -1.0, 1.0)
        return self.policy.unscale_action(scaled), scaled  # type: ignore[attr-defined]

    def _deterministic_actor(self, obs):
        raise NotImplementedError

    def _pretrain(self, batch_size: int) -> None:
        """Regress the actor's deterministic action onto ``init`` (once)."""
        import torch

        self._warm_pretrained = True
        steps = self._warm_cfg.bc_pretrain_steps
        if steps <= 0:
            return
        opt = self.actor.optimizer  # type: ignore[attr-defined]
        mse = float("nan")
        for _ in range(steps):
            obs = self.replay_buffer.sample(batch_size).observations  # type: ignore[attr-defined]
            loss = torch.mean((self._deterministic_actor(obs) - self._warm_ref(obs)) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
            mse = float(loss.item())
        self.warm_log["pretrain_mse"] = mse
        target = getattr(self, "actor_target", None)
        if target is not None:
            target.load_state_dict(self.actor.state_dict())  # type: ignore[attr-defined]

    def _actor_frozen(self) -> bool:
        return (self._warm_init is not None and self.num_timesteps  # type: ignore[attr-defined]
                < self.learning_starts + self._warm_cfg.critic_warmup)  # type: ignore[attr-defined]

    def _begin_warm_train(self, batch_size: int, optimizers: list) -> tuple[bool, Any]:
        """Start one warm ``train`` call: pre-train once, training mode, learning rates;
        returns (actor frozen, replay buffer)."""
        if not self._warm_pretrained:
            self._pretrain(batch_size)
        self.policy.set_training_mode(True)  # type: ignore[attr-defined]
        self._update_learning_rate(optimizers)  # type: ignore[attr-defined]
        buffer = self.replay_buffer  # type: ignore[attr-defined]
        assert buffer is not None
        return self._actor_frozen(), buffer

    def _bc_term(self, obs, pi, q_pi, q_of):
        """``(lambda, w * filtered BC loss)`` for the actor loss ``-lambda Q + bc``:
        ``pi`` the actor's deterministic action, ``q_pi`` the critic values of the
        actor loss (their mean magnitude sets lambda), ``q_of(obs, a)`` the critic."""
        import torch

        lam = 1.0 / (q_pi.abs().mean().detach() + 1e-8)
        a0 = self._warm_ref(obs)
        # relative to the clone's own action size: damping actions are a few per cent
        # of the range, where an absolute MSE would vanish beside the Q term
        size = torch.mean(a0 ** 2) + 1e-6
        err = torch.mean((pi - a0) ** 2, dim=1, keepdim=True) / size
        if self._warm_cfg.q_filter:
            with torch.no_grad():
                keep = (q_of(obs, a0) > q_of(obs, pi.detach())).float()
        else:
            keep = torch.ones_like(err)
        self.warm_log["bc_share"].append(float(keep.mean()))
        return lam, self._warm_cfg.bc_weight * torch.mean(keep * err)


def _td3_class():
    from stable_baselines3 import TD3
    from stable_baselines3.common.utils import polyak_update
    from torch.nn import functional as F

    class _WarmTD3(_WarmStart, TD3):
        """TD3 with the warm start of :mod:`controllers.rl.offpolicy`."""

        def _deterministic_actor(self, obs):
            return self.actor(obs)

        def train(self, gradient_steps: int, batch_size: int = 100) -> None:
            import torch as th

            if self._warm_init is None:
                return super().train(gradient_steps, batch_size)
            frozen, buffer = self._begin_warm_train(
                batch_size, [self.actor.optimizer, self.critic.optimizer])
            actor_losses, critic_losses = [], []
            for _ in range(gradient_steps):
                self._n_updates += 1
                data = buffer.sample(batch_size, env=self._vec_normalize_env)
                discounts = data.discounts if data.discounts is not None else self.gamma
                with th.no_grad():
                    noise = data.actions.clone().data.normal_(0, self.target_policy_noise)
                    noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
                    next_a = (self.actor_target(data.next_observations) + noise).clamp(-1, 1)
                    next_q = th.cat(self.critic_target(data.next_observations, next_a), dim=1)
                    next_q, _ = th.min(next_q, dim=1, keepdim=True)
                    target_q = data.rewards + (1 - data.dones) * discounts * next_q
                current_q = self.critic(data.observations, data.actions)
                critic_loss = sum(F.mse_loss(q, target_q) for q in current_q)
                assert isinstance(critic_loss, th.Tensor)
                critic_losses.append(critic_loss.item())
                self.critic.optimizer.zero_grad()
                critic_loss.backward()
                self.critic.optimizer.step()
                if self._n_updates % self.policy_delay == 0:
                    if not frozen:
                        pi = self.actor(data.observations)
                        q_pi = self.critic.q1_forward(data.observations, pi)
                        if self._warm_cfg.bc_weight > 0:
                            lam, bc = self._bc_term(data.observations, pi, q_pi,
                                                    self.critic.q1_forward)
                            actor_loss = -lam * q_pi.mean() + bc
                        else:
                            actor_loss = -q_pi.mean()
                        actor_losses.append(actor_loss.item())
                        self.actor.optimizer.zero_grad()
                        actor_loss.backward()
                        self.actor.optimizer.step()
                        polyak_update(self.actor.parameters(), self.actor_target.parameters(),
                                      self.tau)
                        polyak_update(self.actor_batch_norm_stats,
                                      self.actor_batch_norm_stats_target, 1.0)
                    polyak_update(self.critic.parameters(), self.critic_target.parameters(),
                                  self.tau)
                    polyak_update(self.critic_batch_norm_stats,
                                  self.critic_batch_norm_stats_target, 1.0)
            self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
            if actor_losses:
                self.logger.record("train/actor_loss", np.mean(actor_losses))
            self.logger.record("train/critic_loss", np.mean(critic_losses))
            return None

    return _WarmTD3


def _sac_class():
    from stable_baselines3 import SAC
    from stable_baselines3.common.utils import polyak_update
    from torch.nn import functional as F

    class _WarmSAC(_WarmStart, SAC):
        """SAC with the warm start of :mod:`controllers.rl.offpolicy`."""

        def _deterministic_actor(self, obs):
            return self.actor(obs, deterministic=True)

        def train(self, gradient_steps: int, batch_size: int = 64) -> None:
            import torch as th

            if self._warm_init is None:
                return super().train(gradient_steps, batch_size)
            optimizers = [self.actor.optimizer, self.critic.optimizer]
            if self.ent_coef_optimizer is not None:
                optimizers.append(self.ent_coef_optimizer)
            frozen, buffer = self._begin_warm_train(batch_size, optimizers)
            target_entropy = float(self.target_entropy)
            ent_coefs, actor_losses, critic_losses = [], [], []
            for step in range(gradient_steps):
                data = buffer.sample(batch_size, env=self._vec_normalize_env)
                discounts = data.discounts if data.discounts is not None else self.gamma
                if self.use_sde:
                    self.actor.reset_noise()
                actions_pi, log_prob = self.actor.action_log_prob(data.observations)
                log_prob = log_prob.reshape(-1, 1)
                if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                    ent_coef = th.exp(self.log_ent_coef.detach())
                    if not frozen:
                        ent_loss = -(self.log_ent_coef
                                     * (log_prob + target_entropy).detach()).mean()
                        self.ent_coef_optimizer.zero_grad()
                        ent_loss.backward()
                        self.ent_coef_optimizer.step()
                else:
                    ent_coef = self.ent_coef_tensor
                ent_coefs.append(ent_coef.item())
                with th.no_grad():
                    next_a, next_logp = self.actor.action_log_prob(data.next_observations)
                    next_q = th.cat(self.critic_target(data.next_observations, next_a), dim=1)
                    next_q, _ = th.min(next_q, dim=1, keepdim=True)
                    next_q = next_q - ent_coef * next_logp.reshape(-1, 1)
                    target_q = data.rewards + (1 - data.dones) * discounts * next_q
                current_q = self.critic(data.observations, data.actions)
                critic_loss = 0.5 * sum(F.mse_loss(q, target_q) for q in current_q)
                assert isinstance(critic_loss, th.Tensor)
                critic_losses.append(critic_loss.item())
                self.critic.optimizer.zero_grad()
                critic_loss.backward()
                self.critic.optimizer.step()
                if not frozen:
                    q_pi = th.cat(self.critic(data.observations, actions_pi), dim=1)
                    min_q_pi, _ = th.min(q_pi, dim=1, keepdim=True)
                    sac_loss = ent_coef * log_prob - min_q_pi
                    if self._warm_cfg.bc_weight > 0:
                        mean_pi = self.actor(data.observations, deterministic=True)

                        def q_min(o, a):
                            return th.min(th.cat(self.critic(o, a), dim=1), dim=1,
                                          keepdim=True)[0]

                        lam, bc = self._bc_term(data.observations, mean_pi,
                                                min_q_pi.detach(), q_min)
                        actor_loss = lam * sac_loss.mean() + bc
                    else:
                        actor_loss = sac_loss.mean()
                    actor_losses.append(actor_loss.item())
                    self.actor.optimizer.zero_grad()
                    actor_loss.backward()
                    self.actor.optimizer.step()
                if step % self.target_update_interval == 0:
                    polyak_update(self.critic.parameters(), self.critic_target.parameters(),
                                  self.tau)
                    polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
            self._n_updates += gradient_steps
            self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
            self.logger.record("train/ent_coef", np.mean(ent_coefs))
            if actor_losses:
                self.logger.record("train/actor_loss", np.mean(actor_losses))
            self.logger.record("train/critic_loss", np.mean(critic_losses))
            return None

    return _WarmSAC


_CLASSES: dict[str, Any] = {}


def warm_class(algo: str):
    """The warm-start subclass of SB3's ``TD3`` (``algo="td3"``) or ``SAC`` (``"sac"``),
    built on first use (importing SB3 costs ~1 s)."""
    if algo not in ("td3", "sac"):
        raise ParameterError(f"warm start is for 'sac' or 'td3', not {algo!r}")
    if algo not in _CLASSES:
        _CLASSES[algo] = _td3_class() if algo == "td3" else _sac_class()
    return _CLASSES[algo]
