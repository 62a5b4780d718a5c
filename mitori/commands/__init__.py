"""The CLI's commands, in the order ``mitori --help`` lists them."""

from mitori.commands import demo, match, run, teach, triangulate

COMMANDS = (demo, run, triangulate, teach, match)
