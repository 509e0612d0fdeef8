"""The committed weights the README's commands use (``.npz`` + JSON sidecar each).

Installed as the package data ``gcrl_ltl.checkpoints``; found with
:mod:`importlib.resources` (``gcrl_ltl.training.checkpoint.shipped_dir`` / ``CHECKPOINT_DIR``).
"""
