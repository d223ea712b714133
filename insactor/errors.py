"""Errors that the command line reports as one line, without a traceback."""


class UserError(Exception):
    """Bad input from the user (a file, a field, a value): printed as one line, exit code 2."""


class ConfigError(UserError):
    """A robot or model config that is malformed or invalid; the message names file, field and value."""

    def __init__(self, path: object, field: str, problem: str):
        self.path = str(path)
        self.field = field
        self.problem = problem
        super().__init__(f"{self.path}: {field}: {problem}")
