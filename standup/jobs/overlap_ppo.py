"""PPO whose update runs beside the next rollout's collection (the speed issue: ``agent.overlap_update=true``).

Synchronous PPO (rsl_rl's ``OnPolicyRunner``) alternates: collect a rollout, update on it, collect the next. On one
H100 at 8192 worlds an iteration's GPU time is 57 % physics and 24 % PPO update (``tools/bench.py --profile
events``, 2026-12-23), and the card has room beside one training (two trainings side by side under MPS ran at
1.61x one alone, ``tools/side_by_side.py``). Here the update of rollout k runs on a second CUDA stream while rollout
k+1 is collected on the env's stream, so the two share the card:

* rollout k+1 is collected by a *behaviour* copy of the actor and critic, the learner as it was before update k
  (one update behind); its storage is the second of two, so the update reads one while the env writes the other;
* the update corrects for that lag as decoupled PPO does (Hilton, Cobbe and Schulman 2022, "Batch size-invariance
  for policy optimization"): the clipped ratio is taken against the *proximal* policy, the learner at the start of
  the update, and each sample is weighted by pi_prox / pi_behaviour. As the weight is positive it scales the
  advantage, so :meth:`OverlapPPO.decouple` writes the proximal log-probabilities, distribution parameters (the KL
  schedule's anchor) and values (the value clip's centre) into the storage and multiplies its advantages by the
  weights; :class:`SyncFreePPO`'s update then runs unchanged. Without lag (behaviour = learner) the weights are 1 and
  the update is SyncFreePPO's;
* the update is SyncFreePPO's generator (one host sync, at its end), advanced a few minibatches after each
  environment step, so the host issues both streams' work in turn from one thread. The two meet once an iteration:
  the update's end, then the behaviour takes the learner's weights.

The loop is :func:`standup.jobs.training.StandUpRunner.learn`'s (it dispatches on this class). A checkpoint holds what
synchronous PPO's would: the update of the iteration it is named after is finished before it is written (the
pipeline drains there, and the next iteration is collected by the learner itself). One GPU only.
"""

from __future__ import annotations

import contextlib
import copy

import torch

from standup.jobs.sync_free_ppo import SyncFreePPO


class OverlapPPO(SyncFreePPO):
    """:class:`SyncFreePPO` with a behaviour actor/critic, a second rollout storage and an update stream (module
    docstring)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if self.is_multi_gpu:
            raise ValueError("agent.overlap_update runs on one GPU; under torchrun use agent.overlap_update=false")
        self.behaviour_actor = copy.deepcopy(self.actor).requires_grad_(False)
        self.behaviour_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.spare_storage = copy.deepcopy(self.storage)
        cuda = torch.device(self.device).type == "cuda"
        self.stream = torch.cuda.Stream(device=self.device) if cuda else None

    # -- collection: the behaviour modules ------------------------------------------------------------------
    @contextlib.contextmanager
    def _behaviour(self):
        learner = self.actor, self.critic
        self.actor, self.critic = self.behaviour_actor, self.behaviour_critic
        try:
            yield
        finally:
            self.actor, self.critic = learner

    def act(self, obs):
        with self._behaviour():
            return super().act(obs)

    def compute_returns(self, obs) -> None:
        """GAE with the behaviour critic, whose values the rollout stored."""
        with self._behaviour():
            super().compute_returns(obs)

    @torch.no_grad()
    def sync_behaviour(self) -> None:
        """The behaviour modules take the learner's weights and normaliser statistics."""
        for behaviour, learner in ((self.behaviour_actor, self._raw_actor), (self.behaviour_critic, self._raw_critic)):
            for b, m in zip(behaviour.state_dict().values(), learner.state_dict().values(), strict=True):
                b.copy_(m)

    def swap_storage(self):
        """Collect into the other storage from now on; returns the one just collected (to update on)."""
        self.storage, self.spare_storage = self.spare_storage, self.storage
        return self.spare_storage

    # -- the update ------------------------------------------------------------------------------------------
    @torch.inference_mode()  # the storage's distribution parameters are inference tensors (written in the rollout)
    def decouple(self, storage) -> torch.Tensor:
        """Turn the behaviour's rollout in ``storage`` into decoupled PPO's (module docstring): the learner's
        (proximal) log-probabilities, distribution parameters and values replace the behaviour's, and the
        advantages are multiplied by pi_prox / pi_behaviour. Returns those weights (shape of the log-probs)."""
        obs = storage.observations.flatten(0, 1)
        actor = self.actor
        actor.distribution.update(actor.mlp(actor.get_latent(obs)))
        log_prob = actor.get_output_log_prob(storage.actions.flatten(0, 1)).view_as(storage.actions_log_prob)
        weights = torch.exp(log_prob - storage.actions_log_prob)
        storage.advantages = storage.advantages * weights
        storage.actions_log_prob.copy_(log_prob)
        for old, prox in zip(storage.distribution_params, actor.output_distribution_params, strict=True):
            old.copy_(prox.view_as(old))
        storage.values.copy_(self.critic(obs).view_as(storage.values))
        return weights

    def overlapped_update(self, storage):
        """The decoupled update on ``storage`` as a generator (:meth:`SyncFreePPO.update_steps`): the first step
        computes the proximal quantities; its return value is the loss dict with the weights' mean and max."""
        weights = self.decouple(storage)
        yield
        losses = yield from self.update_steps(storage)
        mean, top = torch.stack([weights.mean(), weights.max()]).tolist()
        return dict(losses, behaviour_weight_mean=mean, behaviour_weight_max=top)

    def on_update_stream(self):
        """Context: the update's kernels on its own stream (a no-op on the CPU)."""
        return torch.cuda.stream(self.stream) if self.stream is not None else contextlib.nullcontext()

    def wait_for_env(self) -> None:
        """The update stream waits for what the env's stream has issued (the rollout, the behaviour copy)."""
        if self.stream is not None:
            self.stream.wait_stream(torch.cuda.current_stream(self.device))

    def wait_for_update(self) -> None:
        """The env's stream waits for the update stream (before the learner's weights are read)."""
        if self.stream is not None:
            torch.cuda.current_stream(self.device).wait_stream(self.stream)
