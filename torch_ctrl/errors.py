"""The errors torch_ctrl raises on bad input and failed runs; each message names the problem."""


def first_line(exc: object) -> str:
    """The first line of ``exc``'s message (its type's name where it has none): a foreign
    error told in one line."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


class ConfigError(ValueError):
    """A configuration value is out of range, of the wrong kind, or inconsistent with another."""


class CheckpointError(RuntimeError):
    """A checkpoint is damaged, truncated, or does not match the configuration."""


class DivergenceError(RuntimeError):
    """Learning produced a non-finite value (weights, TD error, model); the run stopped."""


class CheckpointMismatchError(CheckpointError, ConfigError):
    """A checkpoint was written for another configuration (bad input: the message names each
    differing key with both values and the command that resumes the checkpoint)."""
