"""rich's classes, imported when a command first builds one (not when the command line starts).

Every command module is imported at start-up (``cli.main`` lists them), and importing rich's
console, table and progress costs 0.05-0.1 s: ``plan`` would pay it before its planning processes
start. The command modules take these names from here at run time (and rich's own classes when
type-checked), so rich is imported the first time one is built, the same class then.
"""

from __future__ import annotations

from typing import Any


def Console(*args: Any, **kwargs: Any) -> Any:  # noqa: N802 - stands for the class
    from rich.console import Console as cls

    return cls(*args, **kwargs)


def Table(*args: Any, **kwargs: Any) -> Any:  # noqa: N802
    from rich.table import Table as cls

    return cls(*args, **kwargs)


def Progress(*args: Any, **kwargs: Any) -> Any:  # noqa: N802
    from rich.progress import Progress as cls

    return cls(*args, **kwargs)


def BarColumn(*args: Any, **kwargs: Any) -> Any:  # noqa: N802
    from rich.progress import BarColumn as cls

    return cls(*args, **kwargs)


def MofNCompleteColumn(*args: Any, **kwargs: Any) -> Any:  # noqa: N802
    from rich.progress import MofNCompleteColumn as cls

    return cls(*args, **kwargs)


def TextColumn(*args: Any, **kwargs: Any) -> Any:  # noqa: N802
    from rich.progress import TextColumn as cls

    return cls(*args, **kwargs)


def TimeElapsedColumn(*args: Any, **kwargs: Any) -> Any:  # noqa: N802
    from rich.progress import TimeElapsedColumn as cls

    return cls(*args, **kwargs)
