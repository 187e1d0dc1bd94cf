"""Controllers: the shared contract (:mod:`.base`) and the schemes, one module per chapter.

:data:`CONTROLLERS` maps the scenario name to the class. Each chapter's controllers derive
from one public class of their family (:class:`Ch4Controller`, :class:`Ch5Controller`,
:class:`Ch6Controller`), which an offline diagnoser may test for to take the in-loop gains.
"""

from ehadata.controllers.base import Controller
from ehadata.controllers.ch4 import Ch4Bctde, Ch4Controller, Ch4Pid, Ch4Proposed
from ehadata.controllers.ch5 import CH5_CONTROLLERS, Ch5Controller
from ehadata.controllers.ch6 import Ch6Controller, Ch6Dseso, Ch6Dsnuio, Ch6Proposed
from ehadata.controllers.open_loop import OpenLoop

CONTROLLERS: dict[str, type[Controller]] = {
    cls.name: cls for cls in (OpenLoop, Ch4Proposed, Ch4Pid, Ch4Bctde, *CH5_CONTROLLERS,
                              Ch6Proposed, Ch6Dseso, Ch6Dsnuio)
}


def register(cls: type[Controller]) -> type[Controller]:
    """Make a controller class available to scenarios under ``cls.name``."""
    CONTROLLERS[cls.name] = cls
    return cls


__all__ = ["CONTROLLERS", "Controller", "register", "OpenLoop", "Ch4Controller", "Ch4Proposed", "Ch4Pid",
           "Ch4Bctde", "Ch5Controller", "Ch6Controller", "Ch6Proposed", "Ch6Dseso", "Ch6Dsnuio"]
