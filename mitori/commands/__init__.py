"""The CLI's commands, in the order ``mitori --help`` lists them."""

from mitori.commands import annotate, calibrate, demo, detect, init, match, run, teach, triangulate, view

COMMANDS = (demo, init, run, calibrate, detect, triangulate, teach, match, annotate, view)
