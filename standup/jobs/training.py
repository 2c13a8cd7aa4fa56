"""Training glue: AgentCfg -> rsl_rl's config dict, a runner with atomic, resumable checkpoints."""

from __future__ import annotations

import math
import os
from pathlib import Path

import torch
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils.logger import Logger

from standup.checkpoint import CKPT_RE, atomic_save, latest_checkpoint, load_checkpoint  # noqa: F401 (re-exported)
from standup.checkpoint import widen_actor_history
from standup.config import AgentCfg
from standup.eval.training_log import PROCESS_AGE, PROCESS_ITERATION
from standup.jobs.std_schedule import set_std_max, std_ceiling
from standup.profiling import process_age


def obs_groups(env_groups) -> dict[str, list[str]]:
    """rsl_rl's ``obs_groups`` for the env's observation groups (names): the actor reads "policy"; the critic
    reads "critic" where the env has that group (asymmetric actor-critic, privileged critic), else "policy"."""
    return {"actor": ["policy"], "critic": ["critic"] if "critic" in env_groups else ["policy"]}


def rsl_rl_cfg(agent: AgentCfg, logger: str = "tensorboard", wandb_project: str = "standup", run_name: str = "",
               env_groups=("policy",)) -> dict:
    """The dict rsl_rl 5.x's OnPolicyRunner reads (``env_groups``: the env's observation group names)."""
    model = {
        "class_name": "rsl_rl.models.MLPModel",
        "hidden_dims": list(agent.hidden_dims),
        "activation": agent.activation,
        "obs_normalization": agent.obs_normalization,
    }
    actor = dict(model, distribution_cfg={"class_name": "GaussianDistribution", "init_std": agent.init_noise_std})
    if logger == "wandb":
        log = {"class_name": "WandbLogWriter", "project_name": wandb_project}
    elif logger == "tensorboard":
        log = "tensorboard"
    elif logger == "jsonl":
        log = {"class_name": "standup.logwriter.JsonlLogWriter"}
    else:
        raise ValueError(f"logger must be 'tensorboard', 'wandb' or 'jsonl', got {logger!r}")
    return {
        "num_steps_per_env": agent.num_steps_per_env,
        "save_interval": agent.save_interval,
        "obs_groups": obs_groups(env_groups),
        "logger": log,
        "run_name": run_name,
        "torch_compile_mode": agent.torch_compile_mode,
        "std_max": [list(map(float, pt)) for pt in agent.std_max] if agent.std_max is not None else None,
        "check_for_nan": False,  # rsl_rl's per-step check (3 host syncs a step); StandUpRunner checks once an iteration
        "actor": actor,
        "critic": dict(model),
        "algorithm": {
            "class_name": ("standup.jobs.sync_free_ppo:SyncFreePPO" if agent.sync_free_update
                           else "rsl_rl.algorithms.PPO"),
            "num_learning_epochs": agent.num_learning_epochs,
            "num_mini_batches": agent.num_mini_batches,
            "clip_param": agent.clip_param,
            "gamma": agent.gamma,
            "lam": agent.lam,
            "value_loss_coef": agent.value_loss_coef,
            "entropy_coef": agent.entropy_coef,
            "learning_rate": agent.learning_rate,
            "max_grad_norm": agent.max_grad_norm,
            "schedule": agent.schedule,
            "desired_kl": agent.desired_kl,
        },
    }


def dist_info() -> tuple[int, int, int]:
    """(rank, local_rank, world_size) as set by torchrun (0, 0, 1 without it)."""
    return int(os.getenv("RANK", "0")), int(os.getenv("LOCAL_RANK", "0")), int(os.getenv("WORLD_SIZE", "1"))


class NonFiniteTrainingError(RuntimeError):
    """The env gave NaN/inf observations or rewards, or a PPO update a NaN/inf loss or policy std: training
    cannot go on from there."""


def _finite(v) -> bool:
    """A loss: rsl_rl's PPO gives floats (no sync); a tensor costs one."""
    return math.isfinite(v) if isinstance(v, (float, int)) else bool(torch.isfinite(torch.as_tensor(v)).all())


class RolloutFlag:
    """Device-side "any non-finite observation / reward" flag over an iteration's rollout, no host sync.

    It stands in for rsl_rl's per-step ``check_nan`` (one host sync per observation group, rewards and dones
    at every policy step); :meth:`step` ORs each step's flags into a device tensor and :class:`FiniteGuard`
    reads them once an iteration. It catches NaN *or* inf (rsl_rl's check: NaN only) in every observation
    group and in the reward, as the learner receives them, plus NaN in float dones. StandUpEnv already
    replaces non-finite observations by 0 (``ObservationManager``) and zeroes (and counts, ``nan_count``)
    non-finite reward terms, so there the flag catches what gets past those: a weighted sum that overflows,
    a NaN gate, an observation group built outside the managers; for any other VecEnv, everything.
    """

    def __init__(self):
        self.names: list[str] = []
        self.bad: torch.Tensor | None = None

    def step(self, obs, rewards: torch.Tensor, dones: torch.Tensor) -> None:
        names = [f"observations '{k}'" for k in obs.keys()] + ["rewards"]
        flags = [~torch.isfinite(v).all() for v in obs.values()] + [~torch.isfinite(rewards).all()]
        if dones.is_floating_point():
            names.append("dones")
            flags.append(torch.isnan(dones).any())
        flags = torch.stack(flags)
        if self.bad is None:
            self.names, self.bad = names, flags
        else:
            self.bad |= flags

    def take(self) -> tuple[list[str], torch.Tensor | None]:
        """(names, device flags) since the last call; the flag starts over."""
        out, self.bad = (self.names, self.bad), None
        return out


class FiniteGuard:
    """Checks each iteration's rollout (a :class:`RolloutFlag`, before the PPO update), then its losses and
    the policy's action std (after it): one host sync each, per iteration.

    Under ``torchrun`` (``world_size`` > 1) each check sums its flags over the ranks in the same sync (one
    all-reduce of a few integers; every rank runs both checks once an iteration, in the same order), so all
    ranks stop at the same point naming the first cause, also where only another rank's worlds went
    non-finite: checked before the update, a NaN reward on one rank never reaches the averaged gradients.
    The message says on how many ranks."""

    def __init__(self, first_iteration: int, last_finite: int | None = None, world_size: int = 1):
        self.iteration, self.last_finite, self.world_size = first_iteration, last_finite, int(world_size)

    def check_rollout(self, rollout: RolloutFlag) -> None:
        names, flags = rollout.take()
        if flags is None:
            return
        counts = self._sum_over_ranks(flags)
        err = self._rollout_error(names, counts, self._ranks(counts))
        if err:
            raise err

    def check(self, loss_dict: dict, action_std: torch.Tensor) -> None:
        """After the update: its losses and the policy std."""
        bad = [k for k, v in loss_dict.items() if v is not None and not _finite(v)]
        std_bad = ~torch.isfinite(action_std).all()
        counts = self._sum_over_ranks(torch.stack([std_bad, torch.tensor(bool(bad), device=std_bad.device)]))
        if counts[1] and not bad:
            bad.append("loss (on another rank)")
        if counts[0]:
            bad.append("policy std")
        if bad:
            raise NonFiniteTrainingError(
                f"training stopped at iteration {self.iteration}: non-finite {', '.join(bad)}{self._ranks(counts)} "
                f"({', '.join(f'{k}={v}' for k, v in loss_dict.items())}); the last finite iteration was "
                f"{self._last()} (resume= continues from the newest checkpoint; lower the learning rate or check "
                "the rewards)")
        self.last_finite, self.iteration = self.iteration, self.iteration + 1

    def check_failure(self, rollout: RolloutFlag, exc: BaseException) -> None:
        """After ``exc`` broke the iteration (e.g. torch refusing a NaN std in the rollout): raise this rank's
        rollout's non-finite env outputs instead, if it had any (no collective: the other ranks may be
        elsewhere)."""
        names, flags = rollout.take()
        try:
            err = flags is not None and self._rollout_error(names, flags.tolist())
        except Exception:  # the device is broken too: keep the original error
            return
        if err:
            raise err from exc

    def _sum_over_ranks(self, flags: torch.Tensor) -> list[int]:
        """Per flag, how many ranks raised it (this rank's 0/1 without torchrun); the one host sync."""
        counts = flags.long()
        if self.world_size > 1:
            torch.distributed.all_reduce(counts)
        return counts.tolist()

    def _ranks(self, counts: list[int]) -> str:
        """' on k of W ranks' where the flags were summed over ranks; '' otherwise."""
        if self.world_size <= 1 or not any(counts):
            return ""
        return f" on {max(counts)} of {self.world_size} ranks"

    def _last(self):
        return "none" if self.last_finite is None else self.last_finite

    def _rollout_error(self, names: list[str], flags: list, where: str = "") -> NonFiniteTrainingError | None:
        env_bad = [n for n, f in zip(names, flags) if f]
        if env_bad:
            return NonFiniteTrainingError(
                f"training stopped at iteration {self.iteration}: non-finite {', '.join(env_bad)} from the env in "
                f"the rollout{where} (NaN/inf); the last finite iteration was {self._last()} (resume= continues from the "
                "newest checkpoint; check the env's observation and reward terms)")
        return None


class EpisodeLogger(Logger):
    """rsl_rl's Logger with its per-step episode bookkeeping kept on the device.

    rsl_rl 5.5 finds the finished episodes of every step with ``nonzero()`` and copies their returns and
    lengths to the host (3 host syncs per policy step); here each step's running sums and done mask are
    stacked on the device and the finished ones go to the host once, when the iteration is logged. The
    reward and length buffers hold the same values in the same order. RND runs keep rsl_rl's path.
    Each logged iteration also gets the process's age and its count of logged iterations (``PROCESS_AGE``,
    ``PROCESS_ITERATION``), from which ``standup.eval.training_log.process_seconds`` gives the run's wall-clock.
    """

    def process_env_step(self, rewards, dones, extras, intrinsic_rewards=None) -> None:
        if self.writer is None or intrinsic_rewards is not None:
            return super().process_env_step(rewards, dones, extras, intrinsic_rewards)
        if "episode" in extras:
            self.ep_extras.append(extras["episode"])
        elif "log" in extras:
            self.ep_extras.append(extras["log"])
        self.cur_reward_sum += rewards
        self.cur_episode_length += 1
        done = dones > 0
        self.__dict__.setdefault("_pending", []).append(
            (done, self.cur_reward_sum.clone(), self.cur_episode_length.clone()))
        self.cur_reward_sum.masked_fill_(done, 0.0)
        self.cur_episode_length.masked_fill_(done, 0.0)

    def flush_episodes(self) -> None:
        """Move the finished episodes' returns and lengths into rsl_rl's buffers (one host copy)."""
        pending = self.__dict__.pop("_pending", None)
        if pending:
            done = torch.stack([p[0] for p in pending])
            finished = torch.stack([torch.stack([p[1] for p in pending])[done],
                                    torch.stack([p[2] for p in pending])[done]]).cpu()
            self.rewbuffer.extend(finished[0].tolist())
            self.lenbuffer.extend(finished[1].tolist())

    def log(self, *args, **kwargs) -> None:
        self.flush_episodes()
        super().log(*args, **kwargs)
        it = kwargs["it"] if "it" in kwargs else args[0]
        age = process_age()
        if self.writer is not None and age is not None:  # the wall-clock of the run, start-up and resumes included
            self._process_iterations = getattr(self, "_process_iterations", 0) + 1  # (standup.eval.training_log)
            self.writer.add_scalar(PROCESS_AGE, age, it)
            self.writer.add_scalar(PROCESS_ITERATION, self._process_iterations, it)


class StandUpRunner(OnPolicyRunner):
    """OnPolicyRunner whose checkpoints are written atomically and carry the env's curriculum state.

    Under ``torchrun`` each process has its own worlds and rsl_rl averages gradients and
    normaliser statistics over ranks; only rank 0 logs and writes checkpoints. CUDA ranks use
    NCCL on ``cuda:<LOCAL_RANK>``; CPU ranks use gloo (for tests and debugging).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.logger.__class__ = EpisodeLogger  # same state, per-step bookkeeping without host syncs

    def _configure_multi_gpu(self) -> None:
        rank, local_rank, world = dist_info()
        self.gpu_world_size, self.gpu_global_rank, self.gpu_local_rank = world, rank, local_rank
        self.is_distributed = world > 1
        if not self.is_distributed:
            self.cfg["multi_gpu"] = None
            return
        self.cfg["multi_gpu"] = {"global_rank": rank, "local_rank": local_rank, "world_size": world}
        cuda = str(self.device).startswith("cuda")
        if cuda and str(self.device) != f"cuda:{local_rank}":
            raise ValueError(f"device {self.device} does not match cuda:{local_rank} for local rank {local_rank}")
        if not torch.distributed.is_initialized():
            torch.distributed.init_process_group(backend="nccl" if cuda else "gloo", rank=rank, world_size=world)
        if cuda:
            torch.cuda.set_device(local_rank)

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> None:
        """rsl_rl's loop; every rollout's observations and rewards (a device-side :class:`RolloutFlag`, filled
        at each step without a host sync, in place of rsl_rl's per-step ``check_nan``) are checked for NaN/inf
        once an iteration before the PPO update, its losses and the policy std after it (and when an error
        breaks the rollout, non-finite env outputs are named as its cause); see :class:`FiniteGuard`."""
        start = self.current_learning_iteration
        world = self.gpu_world_size if self.is_distributed else 1
        guard, rollout = FiniteGuard(start, start - 1 if start > 0 else None, world), RolloutFlag()
        alg, update, process = self.alg, self.alg.update, self.alg.process_env_step
        own = {k: vars(alg)[k] for k in ("update", "process_env_step") if k in vars(alg)}  # e.g. a profiler's

        schedule = self.cfg.get("std_max")

        def ceiling():  # the action std's ceiling for the iteration about to be collected (agent.std_max)
            if schedule is not None:
                set_std_max(alg.get_policy().distribution, std_ceiling(schedule, self.env.training_progress()))

        def checked_update():
            guard.check_rollout(rollout)
            losses = update()
            guard.check(losses, alg.get_policy().output_std)
            ceiling()
            return losses

        def flagged_step(obs, rewards, dones, extras):
            rollout.step(obs, rewards, dones)
            return process(obs, rewards, dones, extras)

        alg.update, alg.process_env_step = checked_update, flagged_step
        ceiling()
        try:
            super().learn(num_learning_iterations, init_at_random_ep_len)
        except NonFiniteTrainingError:
            raise
        except Exception as exc:
            guard.check_failure(rollout, exc)
            raise
        finally:
            for k in ("update", "process_env_step"):  # back to the class's methods (or what was set before)
                if k in own:
                    setattr(alg, k, own[k])
                else:
                    delattr(alg, k)

    def save(self, path: str, infos: dict | None = None) -> None:
        infos = dict(infos or {})
        if hasattr(self.env, "state_dict"):
            infos["env_state"] = self.env.state_dict()
        saved = self.alg.save()
        saved["iter"] = self.current_learning_iteration
        saved["infos"] = infos
        atomic_save(saved, path)
        self.logger.save_model(path, self.current_learning_iteration)

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True, map_location: str | None = None):
        """rsl_rl's ``load`` reading the file weights-only (see :func:`standup.checkpoint.load_checkpoint`)."""
        return self.load_dict(load_checkpoint(path, map_location=map_location), load_cfg, strict)

    def load_dict(self, saved: dict, load_cfg: dict | None = None, strict: bool = True):
        if self.alg.load(saved, load_cfg, strict):
            self.current_learning_iteration = saved["iter"]
        return saved.get("infos")

    def resume(self, path: str) -> None:
        """Continue a run: weights, optimiser, normaliser, iteration counter and curriculum progress."""
        saved = load_checkpoint(path, map_location=getattr(self, "device", "cpu"))
        if "optimizer_state_dict" not in saved:
            raise ValueError(f"{path} holds weights only (a shipped policy, see tools/ship_policy.py): it cannot be "
                             "resumed; fine-tune from it with init_checkpoint=<it> instead")
        infos = self.load_dict(saved) or {}
        self.current_learning_iteration += 1  # the saved iteration was completed
        if hasattr(self.env, "load_state_dict") and "env_state" in infos:
            self.env.load_state_dict(infos["env_state"])

    def init_from(self, path: str) -> None:
        """Fine-tuning start: actor, critic and observation normalisers; fresh optimiser and counter. An actor
        trained without the observation history this task's actor has is widened to it (``widen_actor_history``:
        same actions at the start)."""
        saved = load_checkpoint(path, map_location=getattr(self, "device", "cpu"))
        inputs = int(self.alg.actor.state_dict()["obs_normalizer._mean"].shape[-1])
        saved["actor_state_dict"] = widen_actor_history(saved["actor_state_dict"], inputs)
        self.load_dict(saved, load_cfg={"actor": True, "critic": True, "optimizer": False, "iteration": False})


def strip_checkpoint(src: str | Path, dst: str | Path) -> dict:
    """Write ``src`` without its optimiser state (about a third of the size): actor, critic, their
    observation normalisers, the iteration and the env state stay, enough to play it or to fine-tune
    from it (``init_checkpoint=``), not to resume it. Returns the saved dict."""
    saved = load_checkpoint(src)
    missing = {"actor_state_dict", "critic_state_dict", "iter"} - set(saved)
    if missing:
        raise ValueError(f"{src} is not an rsl_rl checkpoint (missing {sorted(missing)})")
    slim = {k: v for k, v in saved.items() if k != "optimizer_state_dict"}
    atomic_save(slim, dst)
    return slim
