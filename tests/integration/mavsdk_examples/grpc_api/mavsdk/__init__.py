"""`import mavsdk_grpc as mavsdk` for MAVSDK-Python's example scripts, which import `mavsdk` (the gRPC
wrapper's name before 4.0): only on the scripts' PYTHONPATH (tests/integration/mavsdk_examples/README.md).
`mavsdk`, and every `mavsdk.X` the scripts import (`mavsdk.offboard`, ...), are the very modules of
`mavsdk_grpc`, so the scripts' `except OffboardError` catches what its System raises."""
import sys

import mavsdk_grpc

for _name, _module in list(sys.modules.items()):
    if _name.startswith("mavsdk_grpc."):
        sys.modules["mavsdk." + _name[len("mavsdk_grpc."):]] = _module
sys.modules[__name__] = mavsdk_grpc
