"""The CLI's commands, in the order ``mitori --help`` lists them."""

from mitori.commands import calibrate, demo, detect, init, match, run, teach, triangulate

COMMANDS = (demo, init, run, calibrate, detect, triangulate, teach, match)
