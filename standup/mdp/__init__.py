"""The stand-up MDP as small term functions (observations, rewards, terminations, events, curriculum)."""
