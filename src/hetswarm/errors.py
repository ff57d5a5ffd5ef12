"""The one exception type for mistakes a user can make."""


class UserError(ValueError):
    """A bad input: the message names the value and what would be valid."""
