"""``python -m fesgait``."""

from fesgait.cli.app import main

main()
