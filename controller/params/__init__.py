"""Parameters: declared as dataclass fields (:mod:`~controller.params.declare`), served by one protocol
(:mod:`~controller.params.server`) in the controller and the simulator alike."""

from controller.params.declare import ParamSpec, check_fields, param, param_table, with_param
from controller.params.server import DataclassParams, ParamServer, ParamSource

__all__ = ["param", "ParamSpec", "param_table", "with_param", "check_fields", "ParamSource", "DataclassParams",
           "ParamServer"]
