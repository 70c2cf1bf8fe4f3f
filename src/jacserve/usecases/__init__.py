"""The use-case layer: what the CLI and the service both call, above the :class:`~jacserve.Robot` facade.

:mod:`.commands` holds one function per command, by the CLI's names, with the rules that tie
several arguments together written once; :mod:`.analyze` is the main job (every analysis at one
configuration, with its cross-check), as a typed result.
"""
