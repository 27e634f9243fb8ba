"""The one exception type that the CLI turns into a single clear error line."""


class DirlightError(Exception):
    """Bad input or an impossible request; the message is shown to the user as is."""
