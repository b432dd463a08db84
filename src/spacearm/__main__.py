import sys

try:
    from spacearm.cli import console
except KeyboardInterrupt:  # Ctrl-C while the libraries load: quietly, like the CLI
    sys.stderr.write("spacearm: interrupted (SIGINT)\n")
    raise SystemExit(130) from None

raise SystemExit(console())
