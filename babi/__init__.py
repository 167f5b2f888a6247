"""babi: host software for the BaBi transformable phone robot."""

__version__ = "0.1.0"
