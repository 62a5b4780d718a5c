"""The CLI's commands, in the order ``mitori --help`` lists them."""

from mitori.commands import annotate, calibrate, camera_sync, demo, detect, init, match, run, teach, triangulate, view

COMMANDS = (demo, init, run, calibrate, detect, camera_sync, triangulate, teach, match, annotate, view)
