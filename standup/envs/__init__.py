"""Environments: the generic manager-based env (``manager_based_rl_env``) and the stand-up task on it (``standup_env``)."""
