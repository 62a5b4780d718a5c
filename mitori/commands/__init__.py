"""The CLI's commands, in the order ``mitori --help`` lists them."""

from mitori.commands import demo, match, triangulate

COMMANDS = (demo, triangulate, match)
