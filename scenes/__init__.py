"""Runnable scene scripts (``python -m scenes.<name>``) sharing one CLI (see :mod:`scenes.common`)."""
