"""standup: demonstration-guided humanoid stand-up on hard and soft ground (MuJoCo Warp + rsl_rl).

Notebook API (imports happen on first call; ``import standup`` itself loads nothing heavy)::

    import standup
    env = standup.make_env("g1_soft", num_envs=4, device="cpu", floor="hard")
    policy = standup.load_policy("policies/g1_soft_default.pt")   # or an export folder (onnxruntime)
    obs = env.get_observations()
    obs, reward, done, extras = env.step(policy(obs))
"""

from pathlib import Path as _Path

__version__ = "0.1.0"

# Where ``standup.tasks`` comes from. A wheel installs the repository's top-level tasks/ folder as the
# subpackage standup/tasks (pyproject.toml: package-dir), so no top-level module named ``tasks`` is
# installed. The source tree (tests run from the repository root, ``pip install -e .``,
# ``python tools/*.py``) has no standup/tasks/: adding the repository root to this package's search
# path makes ``import standup.tasks`` find tasks/ there. This changes import resolution only.
_here = _Path(__file__).resolve().parent
if not (_here / "tasks").is_dir() and (_here.parent / "tasks" / "__init__.py").is_file():
    __path__.append(str(_here.parent))


def make_env(task: str = "g1_soft", num_envs: int = 1, device: str = "auto", **overrides):
    """A StandUpEnv for a task without Hydra; see :func:`standup.api.make_env`."""
    from standup.api import make_env as _make_env

    return _make_env(task, num_envs, device, **overrides)


def load_policy(path, device: str = "cpu"):
    """A callable policy from a checkpoint (torch) or an export folder (onnxruntime); see :func:`standup.api.load_policy`."""
    from standup.api import load_policy as _load_policy

    return _load_policy(path, device)
