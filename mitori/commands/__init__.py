"""The CLI's commands, in the order ``mitori --help`` lists them."""

from mitori.commands import calibrate, demo, init, match, run, teach, triangulate

COMMANDS = (demo, init, run, calibrate, triangulate, teach, match)
