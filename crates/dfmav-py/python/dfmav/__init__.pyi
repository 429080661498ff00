from os import PathLike
from typing import Any

def version() -> str: ...
def check_scenario(path: str | PathLike[str] | None = None, *, text: str | None = None) -> list[str]: ...
def run_scenario(
    path: str | PathLike[str] | None = None,
    *,
    text: str | None = None,
    log: str | PathLike[str] | None = None,
) -> dict[str, Any]: ...
