"""The CLI's commands, in the order ``mitori --help`` lists them."""

from mitori.commands import calibrate, demo, match, run, teach, triangulate

COMMANDS = (calibrate, demo, run, triangulate, teach, match)
