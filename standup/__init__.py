"""standup: demonstration-guided humanoid stand-up on hard and soft ground (MuJoCo Warp + rsl_rl)."""

__version__ = "0.1.0"
