"""The CLI's commands, in the order ``mitori --help`` lists them."""

from mitori.commands import demo, match, teach, triangulate

COMMANDS = (demo, triangulate, teach, match)
