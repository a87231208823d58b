"""Commands over the model: dgm, igm, idm, criterion, summary."""


def register(subparsers):
    """Add this module's commands to the manip-design parser."""
