"""rsl_rl's PPO update without a host sync per minibatch (the speed issue's "no per-step host syncs" lever).

rsl_rl 5.5's ``PPO.update`` makes the host wait for the device 4 to 6 times per minibatch: three
``.item()`` calls for the logged losses, and one to three Python comparisons of the KL divergence in
the adaptive learning-rate schedule (``if kl_mean > 2 * desired_kl`` is a ``bool()`` of a device
tensor). Each wait drains the GPU queue before the host may launch the next minibatch's kernels.

:class:`SyncFreePPO` runs the same update with the same arithmetic, keeping the two on the device:

* the learning rate is a 0-d tensor on the device, shared by every parameter group, and the KL rule
  is ``torch.where`` on it (same thresholds, factors and bounds as rsl_rl). Adam then needs
  ``fused=True`` (the implementations that take a tensor learning rate without reading it on the host);
* the losses are summed on the device and read once, with the learning rate, at the end of the update.

One host sync per update instead of 4-6 per minibatch. The parameters after an update match rsl_rl's
to float rounding (``tests/test_sync_free_ppo.py``; fused Adam orders its arithmetic differently).
Checkpoints are rsl_rl's format (the learning rate saved as a float), so either class resumes the
other's. RND and symmetry augmentation (unused by standup's tasks) are refused at construction.
"""

from __future__ import annotations

import torch
from rsl_rl.algorithms import PPO
from torch import nn

# rsl_rl 5.5's adaptive schedule (rsl_rl/algorithms/ppo.py): divide or multiply by 1.5, within [1e-5, 1e-2]
LR_FACTOR, LR_MIN, LR_MAX = 1.5, 1.0e-5, 1.0e-2


def adapt_learning_rate(lr: torch.Tensor, kl_mean: torch.Tensor, desired_kl: float) -> torch.Tensor:
    """rsl_rl's KL-adaptive rule as tensor ops (no host sync): lower the step when the minibatch's mean KL
    exceeds twice the target, raise it when the KL is positive and below half the target."""
    lower = torch.clamp(lr / LR_FACTOR, min=LR_MIN)
    raise_ = torch.clamp(lr * LR_FACTOR, max=LR_MAX)
    return torch.where(kl_mean > desired_kl * 2.0, lower,
                       torch.where((kl_mean < desired_kl / 2.0) & (kl_mean > 0.0), raise_, lr))


class SyncFreePPO(PPO):
    """:class:`rsl_rl.algorithms.PPO` whose update syncs the host once (see the module docstring)."""

    def __init__(self, *args, optimizer: str = "adam", **kwargs):
        if kwargs.get("rnd_cfg") or kwargs.get("symmetry_cfg"):
            raise ValueError("SyncFreePPO does not implement RND or symmetry augmentation; use "
                             "rsl_rl.algorithms.PPO (agent.sync_free_update=false) for them")
        if optimizer != "adam":
            raise ValueError(f"SyncFreePPO keeps the learning rate on the device, which needs fused Adam; "
                             f"optimizer={optimizer!r} is not supported (use agent.sync_free_update=false)")
        super().__init__(*args, optimizer=optimizer, **kwargs)
        if self.actor.is_recurrent or self.critic.is_recurrent:
            raise ValueError("SyncFreePPO does not implement recurrent policies; use rsl_rl.algorithms.PPO")
        self._lr = torch.tensor(float(self.learning_rate), dtype=torch.float32, device=self.device)
        params = [p for group in self.optimizer.param_groups for p in group["params"]]
        self.optimizer = torch.optim.Adam(params, lr=self._lr, fused=True)

    # -- checkpoints: rsl_rl's format; loading restores the device learning rate and fused Adam -------------
    def save(self) -> dict:
        """rsl_rl's checkpoint dict, its optimizer state as plain Adam writes it (a float learning rate, step
        counters on the host, ``fused`` unset), so that ``rsl_rl.algorithms.PPO`` resumes it unchanged."""
        saved = super().save()
        opt = saved["optimizer_state_dict"]
        for group in opt["param_groups"]:  # state_dict() made these dicts: safe to change
            group.update(lr=float(group["lr"]), fused=None)
        opt["state"] = {k: dict(st, step=st["step"].cpu()) if "step" in st else st for k, st in opt["state"].items()}
        return saved

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        out = super().load(loaded_dict, load_cfg, strict)
        self._lr.fill_(float(self.learning_rate))
        for group in self.optimizer.param_groups:  # load_state_dict put the saved group's options back
            group.update(lr=self._lr, fused=True, foreach=None)
            for p in group["params"]:
                st = self.optimizer.state.get(p)
                if st and "step" in st:  # fused Adam keeps its step counters beside the parameters
                    st["step"] = st["step"].to(device=p.device, dtype=torch.float32)
        self.learning_rate = float(self.learning_rate)
        return out

    # -- the update ----------------------------------------------------------------------------------------
    def update(self) -> dict[str, float]:
        """rsl_rl's ``PPO.update`` (non-recurrent, no RND/symmetry) with the learning rate and the loss sums
        kept on the device; one ``tolist()`` at the end."""
        sums = torch.zeros(3, device=self.device)  # value, surrogate, entropy
        adaptive = self.desired_kl is not None and self.schedule == "adaptive"
        for batch in self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs):
            if self.normalize_advantage_per_mini_batch:
                with torch.no_grad():
                    batch.advantages = (batch.advantages - batch.advantages.mean()) / (batch.advantages.std() + 1e-8)
            with torch.amp.autocast(device_type=torch.device(self.device).type, enabled=self.use_mixed_precision,
                                    dtype=torch.bfloat16):
                self.actor(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[0],
                           stochastic_output=True)
                actions_log_prob = self.actor.get_output_log_prob(batch.actions)
                values = self.critic(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[1])
                distribution_params = tuple(self.actor.output_distribution_params)
                entropy = self.actor.output_entropy

                if adaptive:
                    with torch.inference_mode():
                        kl_mean = torch.mean(self.actor.get_kl_divergence(batch.old_distribution_params,
                                                                          distribution_params))
                        if self.is_multi_gpu:  # every rank then computes the same rate: no broadcast needed
                            torch.distributed.all_reduce(kl_mean, op=torch.distributed.ReduceOp.SUM)
                            kl_mean /= self.gpu_world_size
                        new_lr = adapt_learning_rate(self._lr, kl_mean, self.desired_kl)
                    self._lr.copy_(new_lr)

                ratio = torch.exp(actions_log_prob - torch.squeeze(batch.old_actions_log_prob))
                surrogate = -torch.squeeze(batch.advantages) * ratio
                surrogate_clipped = -torch.squeeze(batch.advantages) * torch.clamp(
                    ratio, 1.0 - self.clip_param, 1.0 + self.clip_param)
                surrogate_loss = torch.max(surrogate, surrogate_clipped).mean()

                if self.use_clipped_value_loss:
                    value_clipped = batch.values + (values - batch.values).clamp(-self.clip_param, self.clip_param)
                    value_loss = torch.max((values - batch.returns).pow(2),
                                           (value_clipped - batch.returns).pow(2)).mean()
                else:
                    value_loss = (batch.returns - values).pow(2).mean()

                entropy_mean = entropy.mean()
                loss = surrogate_loss + self.value_loss_coef * value_loss - self.entropy_coef * entropy_mean

            self.optimizer.zero_grad()
            loss.backward()
            if self.is_multi_gpu:
                self.reduce_parameters()
            nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
            nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
            self.optimizer.step()
            sums += torch.stack([value_loss, surrogate_loss, entropy_mean]).detach().float()

        obs = self.storage.observations.flatten(0, 1)
        self.actor.update_normalization(obs)
        self.critic.update_normalization(obs)

        num_updates = self.num_learning_epochs * self.num_mini_batches
        # the update's one host sync (rsl_rl's normaliser updates above copy a tensor made from Python data to the
        # device, each a blocking copy too: the first waits for the minibatches' kernels)
        *means, lr = torch.cat([sums / num_updates, self._lr.view(1)]).tolist()
        self.learning_rate = lr
        self.storage.clear()
        return dict(zip(("value", "surrogate", "entropy"), means))
