"""Offline motion authoring: key-pose synthesis (``synth``, ``keyposes``), re-targeting fixes (``retarget``),
re-timing (``timing``) and the kinematic/PD checks (``checks``) that tools/make_default_motion.py and
tools/convert_motion.py use. The env needs none of it; it loads finished motions through ``standup.motion``
(the BONES-SEED loader's ``height="body"|"balanced"`` corrections call ``retarget`` while a .csv is read).
"""
