"""What each command does, beyond parsing its arguments: glue over the packages below (a run's
folder with the paper's outputs, the small commands' text).

:func:`add_commands` registers the commands whose parsers live here rather than in twin/cli.py
(``twin log``, ``twin diagnose-log``, ``twin benchmark-logs``, ``twin fleet``,
``twin sweep``); each imports what it runs only when it runs."""


def add_commands(command) -> None:
    """Register them with the command line's ``command(name, func, help)``."""
    from twin.commands import fleet, log_diagnosis

    log_diagnosis.add_log_commands(command)
    fleet.add_commands(command)
