"""mitori (見取り): the application on top of the four stages — CLI, run configs, pipeline, demo scene."""

from base.files import package_version

__version__ = package_version()
