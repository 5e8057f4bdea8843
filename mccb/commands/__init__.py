"""The commands of ``mccb`` (see :mod:`mccb.cli`), one module each, and their shared options.

A command module has ``HELP`` (one line), optionally ``DESCRIPTION``,
``add_arguments(parser)`` and ``run(args) -> int``. The core's commands are
listed in :data:`mccb.cli.CORE_COMMANDS`; other packages add theirs through the
``mccb.commands`` entry-point group. :mod:`mccb.commands.options` builds the
options every command shares (``--out/--force``, ``--rail-dir``, ``--workers``,
``--seed``, comma lists, via nodes).
"""

__all__ = []  # a namespace of command modules: each is loaded by name (mccb.cli)
