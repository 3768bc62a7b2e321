"""The ``jtongue`` command line.
"""

from ._main import (
    SUBCOMMAND_MODULES as SUBCOMMAND_MODULES,
    build_parser as build_parser,
    main as main,
)
