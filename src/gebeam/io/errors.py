"""The error of a bad model file, in a module of its own: the command catches it without importing
the model file machinery (pydantic), which only the commands that read model files need."""

from __future__ import annotations

__all__ = ["ModelFileError"]


class ModelFileError(ValueError):
    """A model file (or an override, or a model to save) is not valid.

    ``str(error)`` is one line ``<file>: <key path>: <what is wrong>``; ``errors`` holds every problem
    found as ``(key path, what)`` pairs (the message shows the first and counts the others).
    """

    def __init__(self, source: str, errors: list[tuple[str, str]]):
        self.source = source
        self.errors = list(errors)
        path, what = self.errors[0]
        msg = f"{source}: {path}: {what}" if path else f"{source}: {what}"
        if len(self.errors) > 1:
            n = len(self.errors) - 1
            msg += f" (and {n} more error{'s' if n > 1 else ''})"
        super().__init__(msg)

    @property
    def path(self) -> str:
        return self.errors[0][0]
