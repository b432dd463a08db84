"""(being written)"""

HELP = "(being written)"


def add_arguments(parser) -> None:
    pass


def run(args) -> int:
    raise SystemExit("spacearm tune: not available yet")
